"""The physical stages of one explicit step, as ``ti.func``s on :class:`~taichi_dem.program.Program`.

Each module is one stage (paper eqs. 1-14), written for one case ``c`` of the batch and one row
``i`` of its grid, so that the same code runs serial per case (many steps per launch, small grids
on the CPU) or parallel over (case, row) (large grids, GPUs):

    geometry     tributary lengths, joint weights, supported nodes, joint angles
    bending      theta from w, M = k theta or the plastic return map, fracture   (eqs. 1, 3, 8-14)
    twisting     twist of each cell and its moment, broken with a crack          (eqs. 2, 4)
    contact      Hertz (or linear) contact of the rigid ball with the element spheres
    shear        equivalent shear, m dv/dt = sum Q + loads + contact, leapfrog   (eqs. 5-7)
    diagnostics  the energy ledger and the recorded samples
"""

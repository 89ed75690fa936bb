"""The forces of one explicit step, as ``ti.func``s on :class:`~taichi_dem.sim.program.Program`.

Each module is one force (paper eqs. 1-14), written for one case ``c`` of the batch and one row
``i`` of its grid, so that the same code runs serial per case (many steps per launch, small grids
on the CPU) or parallel over (case, row) (large grids, GPUs):

    bending      theta from w, M = k theta or the plastic return map, fracture   (eqs. 1, 3, 8-14)
    twisting     twist of each cell and its moment, broken with a crack          (eqs. 2, 4)
    membrane     von Karman membrane joints, or section points on the links (N, M from fibres)
    contact      Hertz (or linear) contact of the rigid ball with the element spheres
    shear        equivalent shear: the nodal force from the moments, loads and contact (eqs. 5-7)
    plasticity   the paper's moment-angle law (eq. 12) and its return map
    section      layered fibre sections (elastic-perfectly plastic fibres)

The geometry they share is in ``sim.geometry``, the time integration in ``sim.integrate``.
"""

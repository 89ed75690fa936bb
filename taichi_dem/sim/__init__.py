"""The compiled engine (Taichi): state fields, the forces of one explicit step and its integration.

    program      Program: the fields of a batch of cases in a box of nodes, the kernels that start,
                 advance and diagnose them, and the process-wide pool of compiled programs
    geometry     tributary lengths, node masses, joint weights, supports, joint angles
    forces/      one module per force: bending, twisting, membrane (and its section points),
                 contact, equivalent shear; the moment-angle law (plasticity) and fibre sections
    integrate    the leapfrog update of a node and its kinetic energy
    ledger       indices of the energy ledger and the stages' modes
"""

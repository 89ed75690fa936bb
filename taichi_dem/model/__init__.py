"""What a case is, in plain Python (no Taichi): the inputs a user writes and the numbers derived
from them.

    material, plate, loads, ball   the user's objects (validated on construction)
    case                           one simulation's definition: plate, loads, ball and the options
    structure                      what decides the compiled code (Physics), the grouping key of
                                   cases that step together (Structure) and each case's row of
                                   run-time parameters (the layout the kernels read)
    exact                          closed-form solutions: beams and plates under step loads,
                                   Hertz contact, the stiffnesses the model is checked against
"""

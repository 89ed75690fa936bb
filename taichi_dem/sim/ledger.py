"""Indices of the per-case diagnostics vector (the energy ledger and counters)."""

KE, KE_MOD, ELASTIC, PLASTIC_WORK, FRACTURE, CONTACT_E, EXT_WORK, BALL_KE, BALL_KE_MOD, \
    CONTACT_FORCE, YIELDED, BROKEN, MEMBRANE, N_DIAG = range(14)
# MEMBRANE: the membrane part of ELASTIC (von Karman kinematics; ELASTIC includes it)
CUMULATIVE = (PLASTIC_WORK, FRACTURE, EXT_WORK)   # summed over the run; the others are recomputed

# modes of the passes (sim.terms): a time step, the diagnostics at the current state (the state is
# not advanced), the linear elastic operator (force = -K w), the elastic moments of the state (the
# joints' moments only, no node update: the start of a breakable plate)
STEP, DIAGNOSE, OPERATOR, MOMENTS = 1, 2, 3, 4
NO_BAD_STEP = 2**31 - 1

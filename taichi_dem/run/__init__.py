"""Running cases: grouping and launching, scheduling, instability checks and read-out.

    simulation   Simulation: one case, its run, its outputs
    ensemble     Ensemble: many cases stepped together, grouped by structure
    stop         stop conditions (the ball stopped, went through, ...)
    progress     the progress bar of a run
    stability    the critical time step (Lanczos estimates of the largest eigenvalue)
    statics      static solutions (Newton on the model's own energy)
"""

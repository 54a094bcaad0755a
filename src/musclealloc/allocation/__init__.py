"""Allocation (layer 5): the per-frame problem (linear in the multipliers and activations), the
criteria, the NATIVE solver, the solver registry and backends, the certified solution.

Examples:
    One joint driven by one driver, two muscles of F0 = f_ce = 1000 N (no passive force) with
    moment arms 0.04 m and 0.01 m (``χ = f_ce r`` = 40 and 10 N·m per unit activation), and a
    required moment of 18 N·m (``b = −18``: with the balanced multiplier λ = 0 the equation
    ``Φ_qᵀλ − χᵀa = b`` reads 40 a₁ + 10 a₂ = 18). Worked by hand: min Σa³ has 3a_i² = y χ_i,
    so a ∝ √χ = (2, 1) k and 90 k = 18: a = (0.4, 0.2), F = (400, 200) N, Σa³ = 0.072;
    min max a_i loads both equally, 50 a = 18: a = 0.36. (``epsilon=0`` makes the balance
    exact; the default ε = 1e-4 N·m lets the moment fall short by ε, a = 0.399998.)

    >>> import numpy as np
    >>> from musclealloc.allocation.core import allocate
    >>> from musclealloc.allocation.problem import AllocationProblem
    >>> problem = AllocationProblem(
    ...     phi_q=np.ones((1, 1, 1)),                   # (n_frames, n_c, n_q): the driver
    ...     chi=np.array([[[40.0], [10.0]]]),           # (n_frames, n_m, n_q), N·m
    ...     b=np.array([[-18.0]]),                      # (n_frames, n_q), N·m
    ...     f_ce=np.full((1, 2), 1000.0), f_pe=np.zeros((1, 2)), f0=np.full(2, 1000.0),
    ...     balanced=[0], muscle_names=["long_arm", "short_arm"])
    >>> res = allocate(problem, criterion="cubic", epsilon=0.0)
    >>> res.status.tolist(), res.solver
    (['optimal'], 'NATIVE')
    >>> res.activations, res.forces                 # (n_frames, n_m); forces in N
    (array([[0.4, 0.2]]), array([[400., 200.]]))
    >>> res.objective                               # Σa³ per frame
    array([0.072])
    >>> allocate(problem, criterion="minmax", epsilon=0.0).activations
    array([[0.36, 0.36]])

    The same as tables, one row per frame (``res.tables()``: activations, forces, frames):

    >>> res.to_dataframe("forces")                  # N
       long_arm  short_arm
    0     400.0      200.0
    >>> res.to_dataframe("frames")[["status", "objective", "n_saturated"]]
        status  objective  n_saturated
    0  optimal      0.072            0
"""

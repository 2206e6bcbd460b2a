"""Stage 3, design: the observer gains and their exact discretization.

:mod:`~.observer` (K_e, K_p, observability, stability, eq. 14-22) and :mod:`~.discretize`
(zero-order hold, predictor and innovation form, the float64 L0 reference).
"""

"""Stage 5, tuning: the MPGA search of K_p.

:mod:`~.mpga` (the generic minimizer), :mod:`~.tune` (fitness J of eq. 23 and the tuning
run) and :mod:`~.tuned_config` (the tuned ``gains.yaml``).
"""

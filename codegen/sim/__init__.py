"""Stage 4, sim: the section 4 scenario run on the truth plant and the observers.

:mod:`~.scenario` (closed loop, trajectory, observer estimates, error metrics), its
reference motions (:mod:`~.motion`) and :mod:`~.batch` (many observers side by side, for
the tuner).
"""

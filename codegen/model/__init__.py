"""Stage 2, model: the physics of the arm.

:mod:`~.modal` (the assumed-modes model the observer is designed on, paper eq. 2-11) and
:mod:`~.fe_plant` (the finite-element truth plant observers are judged against).
"""

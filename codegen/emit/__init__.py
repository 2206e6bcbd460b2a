"""Stage 7, emit: the firmware folder, C text out, written atomically.

:mod:`~.pipeline` (config to folder: :func:`~.pipeline.generate`), :mod:`~.casadi_step`
(the observer step through CasADi), :mod:`~.can_codecs` and :mod:`~.app_context` (the CAN
codecs and the view-model of the CAN application), :mod:`~.render` (the Jinja2 templates),
:mod:`~.c_literals` (float32 literals), :mod:`~.resources` (where the templates live) and
:mod:`~.output` (the atomic writer).
"""

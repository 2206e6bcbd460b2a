"""Grey-box identification of the arm from a recorded run (``tflm-codegen identify``).

:mod:`~.record` (the samples, from a CSV; bus logs: the harness's ``sensor_log``),
:mod:`~.beam_fit` (payload, Young's modulus, structural damping from w(L) driven by the
measured slider motion), :mod:`~.friction_fit` (guide friction, slider mass from the
slider's balance of forces), :mod:`~.identify` (both, intervals, fit %),
:mod:`~.identified_config` (the identified ``gains.yaml``) and :mod:`~.plan` (the run to
record).
"""

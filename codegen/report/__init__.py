"""Stage 6, report: what a design does, in numbers and figures.

:mod:`~.design_report` (``report.json`` and ``tflm-codegen check``) and
:mod:`~.paper_section4` (the paper's section 4 reproduced: Figs. 4-8, error table).
"""

"""Subcommands of the ``tflm-codegen`` command line, one module each with ``add_subparser()``.

Registered in the entry-point group ``tflm_codegen.commands`` (``pyproject.toml``), which
:mod:`tflm_codegen.cli` reads; :mod:`~.helpers` holds what they share (option parsers),
:mod:`~.progress` their progress display on stderr.
"""

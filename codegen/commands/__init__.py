"""Subcommands of the ``tflm-codegen`` command line, one module each with ``add_subparser()``."""

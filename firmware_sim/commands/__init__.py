"""The harness's subcommands of ``tflm-codegen`` (``hil``, ``replay``), one module each.

Registered in the entry-point group ``tflm_codegen.commands`` like the design-time ones.
"""

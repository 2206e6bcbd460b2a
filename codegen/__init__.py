"""tflm-codegen: a vibration observer of a flexible arm, from a YAML config to C99 firmware.

The design-time stages (config, model, design, sim, tuning, report, emit, with the CAN map
beside the config) are subpackages of this package, one stage each; the command line is
:mod:`tflm_codegen.cli`, the Python API :mod:`tflm_codegen.api` (imported on its own:
``from tflm_codegen import api``). The run-time harness is :mod:`tflm_codegen.firmware_sim`.
"""

if __name__ != "tflm_codegen":     # e.g. `import codegen` from the checkout root
    raise ImportError(f"the folder {__name__}/ is the package tflm_codegen: install the "
                      f"project (pip install .) and import tflm_codegen, not {__name__}")

__version__ = "0.1.0"

"""Run-time harness of tflm-codegen: builds the emitted C and runs it on each verification rung.

It consumes the generated folder and the physics of :mod:`tflm_codegen`; nothing of the
design-time package imports it.

* :mod:`~.toolchain`: strict host and Cortex-M4F builds, the emulated MCU, the replay programs
  and the CAN application as a host library (rungs L1-L3);
* :mod:`~.hil`: hardware in the loop over CAN (lanes vcan, uml, inproc; plant node,
  records, offline replay of bus logs) (rung L4);
* :mod:`~.commands`: the ``hil`` and ``replay`` subcommands.
"""

if __name__ != "tflm_codegen.firmware_sim":     # e.g. `import firmware_sim` from the checkout
    raise ImportError(f"the folder {__name__}/ is the package tflm_codegen.firmware_sim: "
                      "install the project (pip install .) and import "
                      f"tflm_codegen.firmware_sim, not {__name__}")

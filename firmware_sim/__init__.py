"""Run-time harness of tflm-codegen: builds the emitted C and runs it on each verification rung.

Modules of the build/run infrastructure (rungs L1-L3):

* :mod:`firmware_sim.toolchain` — strict host and Cortex-M4F compiles, size, stack usage,
  symbol and include checks;
* :mod:`firmware_sim.qemu` — semihosted runs on the emulated MPS2 AN386 board and exact
  instruction counts.
"""

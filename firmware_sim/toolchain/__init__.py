"""Building and running the generated C: toolchains, qemu, replay programs, the CAN library.

:mod:`~.toolchain` (strict host and Cortex-M4F compiles, size, stack, symbols),
:mod:`~.qemu` (semihosted runs, exact instruction counts), :mod:`~.replay` and
:mod:`~.can_app` (the replay programs of a generated folder; the application as a ctypes
library), :mod:`~.firmware` (the SocketCAN port as a process) and :mod:`~.float_error`
(rigorous float32 error bounds).
"""

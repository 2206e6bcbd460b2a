"""Hardware in the loop: the firmware against the Python FE plant over CAN.

:mod:`~.lanes` (vcan, inproc behind ``can.BusABC``), :mod:`~.uml` (kernel SocketCAN inside
User-Mode Linux), :mod:`~.inproc` (the application on python-can ``virtual``),
:mod:`~.can_codec` (the Python codec of the DBC), :mod:`~.plant_node`, :mod:`~.records`,
:mod:`~.run` (one HIL run) and :mod:`~.replay_log` (a bus log through the host build).
"""

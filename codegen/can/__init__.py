"""The CAN map, below the config: settings, frame layout, DBC and E2E protection.

:mod:`~.settings` (the typed ``can:`` section and its defaults), :mod:`~.layout` (every
frame and signal, bit positions), :mod:`~.dbc` (the DBC writer and strict reader: the one
source of truth downstream), :mod:`~.e2e` (CRC-8 and alive counter). Nothing here knows the
rest of the config.
"""

"""The CAN map, below the config: settings, frame layout, DBC and E2E protection.

:mod:`~.settings` (the typed ``can:`` section and its defaults), :mod:`~.layout` (every
frame and signal, bit positions), :mod:`~.dbc` (the DBC writer and strict reader: the one
source of truth downstream), :mod:`~.e2e` (AUTOSAR E2E profile 2:
CRC-8H2F and DataIDList; the receiver's counter rule). Nothing here knows the
rest of the config.
"""

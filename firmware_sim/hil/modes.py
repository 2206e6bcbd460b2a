"""The run modes and bus-log names of ``tflm-codegen hil``, apart from the run itself.

Standard library only: the command line checks its options against these before it
imports the harness (NumPy, SciPy, the design), so that a bad option or config is refused
without that start-up (:mod:`tflm_codegen.firmware_sim.hil.run` re-exports them).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["LOG_SUFFIXES", "MODES", "log_suffix_ok"]

MODES = {"lockstep": ("event",), "realtime": ("periodic", "event")}
"""Run mode -> the firmware scheduling modes it allows, the default first. A realtime run
defaults to ``periodic``: an observer node on a real bus publishes its estimate frames
cyclically on its own timer (their DBC ``GenMsgCycleTime``), not in step with the sensor
node's clock; ``event`` (stepping on each sensor frame) is the alternative."""

LOG_SUFFIXES = (".log", ".asc", ".blf", ".csv", ".trc", ".db")
"""Bus log formats python-can both writes (:class:`can.Logger`) and reads back
(:class:`can.LogReader`, used by ``tflm-codegen replay``); ``.log`` is candump ``-L``."""


def log_suffix_ok(name: str) -> bool:
    """Whether ``name`` ends in one of :data:`LOG_SUFFIXES` (case-insensitive)."""
    return Path(name).suffix.lower() in LOG_SUFFIXES and Path(name).name == name

"""The run modes and bus-log names of ``tflm-codegen hil``, apart from the run itself.

Standard library only (and :mod:`tflm_codegen.firmware_sim.toolchain.scheduling`, which is
too): the command line checks its options against these before it
imports the harness (NumPy, SciPy, the design), so that a bad option or config is refused
without that start-up (:mod:`tflm_codegen.firmware_sim.hil.run` re-exports them).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Literal, get_args

from tflm_codegen.firmware_sim.toolchain.scheduling import Scheduling

__all__ = ["COMPRESSIBLE_LOG_SUFFIXES", "LANES", "LOG_SUFFIXES", "MODES", "Lane", "Mode",
           "log_suffix_ok", "log_suffixes_text", "missing_log_package"]

Lane = Literal["vcan", "uml", "inproc", "pil"]
"""Where a run's firmware and bus live, as ``tflm-codegen hil --lane`` takes them
(:mod:`tflm_codegen.firmware_sim.hil.lanes`)."""

LANES: tuple[Lane, ...] = get_args(Lane)

Mode = Literal["lockstep", "realtime"]
"""How a run paces the sensor node: in step with the firmware's answers, or on the clock."""

MODES: dict[Mode, tuple[Scheduling, ...]] = {"lockstep": ("event",),
                                             "realtime": ("periodic", "event")}
"""Run mode -> the firmware scheduling modes it allows, the default first. A realtime run
defaults to ``periodic``: an observer node on a real bus publishes its estimate frames
cyclically on its own timer (their DBC ``GenMsgCycleTime``), not in step with the sensor
node's clock; ``event`` (stepping on each sensor frame) is the alternative."""

LOG_SUFFIXES = (".log", ".asc", ".blf", ".csv", ".trc", ".db", ".mf4")
"""Bus log formats python-can both writes (:class:`can.Logger`) and reads back
(:class:`can.LogReader`, used by ``replay`` and ``identify``): every one it has but its
``.txt`` printout, which no reader reads; ``.log`` is candump ``-L``."""

COMPRESSIBLE_LOG_SUFFIXES = (".log", ".asc", ".csv", ".trc")
"""The formats python-can also writes and reads gzip-compressed (``bus.log.gz``)."""

_OPTIONAL_PACKAGES = {".mf4": "asammdf"}
"""Formats whose python-can reader and writer need an optional package."""


def log_suffix_ok(name: str) -> bool:
    """Whether ``name`` is a plain file name ending in one of :data:`LOG_SUFFIXES`, or in
    one of :data:`COMPRESSIBLE_LOG_SUFFIXES` and ``.gz`` (case-insensitive)."""
    path = Path(name)
    suffixes = [s.lower() for s in path.suffixes]
    if path.name != name or not suffixes:
        return False
    if suffixes[-1] == ".gz":
        return len(suffixes) >= 2 and suffixes[-2] in COMPRESSIBLE_LOG_SUFFIXES
    return suffixes[-1] in LOG_SUFFIXES


def log_suffixes_text() -> str:
    """The allowed log names, for messages: ``.log, .asc, ... or .mf4 (... also .gz)``."""
    return (f"{', '.join(LOG_SUFFIXES[:-1])} or {LOG_SUFFIXES[-1]} "
            f"({', '.join(COMPRESSIBLE_LOG_SUFFIXES)} also gzip-compressed, e.g. .log.gz)")


def missing_log_package(name: str) -> str | None:
    """The optional package the log format of ``name`` needs and this Python lacks, or None."""
    package = _OPTIONAL_PACKAGES.get(Path(name).suffix.lower())
    return package if package is not None and importlib.util.find_spec(package) is None else None

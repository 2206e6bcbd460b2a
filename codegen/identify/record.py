"""A recorded run of the arm, one row per sample: what ``identify`` fits the model to.

From a bus log (the Sensor frames, :mod:`tflm_codegen.firmware_sim.hil.sensor_log`) or from
a CSV file with a header line and the columns :data:`CSV_COLUMNS` (SI units; any other
column is ignored): ``t_s`` the sample time stamps in s, ``slider_position_m`` the encoder's
Z in m, ``tip_deflection_m`` the tip sensor's w(L) in m (relative to the slider),
``force_N`` the drive force in N held from this sample to the next.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tflm_codegen.errors import TflmError

__all__ = ["CSV_COLUMNS", "MIN_SAMPLES", "SAMPLE_TIME_TOLERANCE", "Record", "RecordError",
           "read_csv"]

CSV_COLUMNS = ("t_s", "slider_position_m", "tip_deflection_m", "force_N")
MIN_SAMPLES = 500
"""Fewest samples a record must hold (0.5 s at 1 kHz: a few cycles of the first mode)."""
SAMPLE_TIME_TOLERANCE = 0.02
"""Largest relative difference between the record's median sample interval and
``observer.sample_time``."""


class RecordError(TflmError):
    """The record cannot be used (unreadable, too short, another sample time, gaps)."""


@dataclass(frozen=True)
class Record:
    """Samples k = 0..N-1 every ``sample_time`` s.

    Attributes
    ----------
    slider_position, tip_deflection, force : numpy.ndarray
        Z (m), w(L) (m) and the force (N) held over [t_k, t_k+1), shape (N,).
    sample_time : float
        s.
    source : str
        Where the samples come from (a path), for messages and reports.
    """

    slider_position: np.ndarray
    tip_deflection: np.ndarray
    force: np.ndarray
    sample_time: float
    source: str

    @property
    def duration(self) -> float:
        """N * sample_time in s."""
        return self.slider_position.size * self.sample_time

    @classmethod
    def from_times(cls, times: np.ndarray, values: np.ndarray, sample_time: float,
                   source: str) -> Record:
        """A record from time-stamped rows ``values`` (N, 3: Z, w(L), F).

        Raises
        ------
        RecordError
            Fewer than :data:`MIN_SAMPLES` rows, non-finite values, times not increasing,
            a median interval off ``sample_time`` by more than
            :data:`SAMPLE_TIME_TOLERANCE`, or a gap (a missing sample).
        """
        times = np.asarray(times, dtype=float)
        values = np.asarray(values, dtype=float)
        if times.size < MIN_SAMPLES:
            raise RecordError(f"{source}: holds {times.size} samples; at least {MIN_SAMPLES} "
                              "(a few cycles of the first mode) are allowed")
        if not (np.isfinite(times).all() and np.isfinite(values).all()):
            raise RecordError(f"{source}: holds a non-finite time or value; finite numbers "
                              "are allowed")
        steps = np.diff(times)
        if (steps <= 0.0).any():
            row = int(np.argmax(steps <= 0.0)) + 2
            raise RecordError(f"{source}: sample {row} is not later than the one before; "
                              "increasing times are allowed")
        median = float(np.median(steps))
        if abs(median / sample_time - 1.0) > SAMPLE_TIME_TOLERANCE:
            raise RecordError(f"{source}: samples come every {median:.6g} s; the config's "
                              f"observer.sample_time {sample_time:g} s (within "
                              f"{SAMPLE_TIME_TOLERANCE:.0%}) is allowed")
        gaps = steps > 1.5 * sample_time
        if gaps.any():
            row = int(np.argmax(gaps)) + 1
            raise RecordError(f"{source}: {int(gaps.sum())} gap(s) between samples, the first "
                              f"after sample {row} (t = {times[row - 1]:.6g} s, "
                              f"{steps[row - 1]:.3g} s); a run without missing samples is "
                              "allowed")
        return cls(values[:, 0].copy(), values[:, 1].copy(), values[:, 2].copy(),
                   float(sample_time), source)


def read_csv(path: Path, sample_time: float) -> Record:
    """The record of the CSV file ``path`` (module doc).

    Raises
    ------
    RecordError
        Unreadable, a column missing, a value that is not a number, or a bad record
        (:meth:`Record.from_times`).
    """
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise RecordError(f"{path}: has no column {missing[0]}; a header line with "
                                  f"{', '.join(CSV_COLUMNS)} is allowed")
            rows = [[_number(row[c], path, number, c) for c in CSV_COLUMNS]
                    for number, row in enumerate(reader, 2)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RecordError(f"{path}: cannot be read ({exc}); a UTF-8 CSV file is "
                          "allowed") from None
    table = np.array(rows, dtype=float).reshape(-1, len(CSV_COLUMNS))
    return Record.from_times(table[:, 0], table[:, 1:], sample_time, str(path))


def _number(text: str | None, path: Path, line: int, column: str) -> float:
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise RecordError(f"{path}: line {line} column {column} is {text!r}; a finite number "
                          "is allowed")
    return value

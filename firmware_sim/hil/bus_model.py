"""The bus between the sensor node and the observer in a realtime HIL run.

A real observer node does not share a clock with the node that samples the arm: its
crystal drifts against the sensor node's (tens of ppm), the sensor frames leave with jitter
(the sensor node's scheduling, bus arbitration), and a frame is occasionally lost (a
receive FIFO overrun), duplicated (a gateway repeating it) or overtaken by the next one.
:class:`BusModel` states such a bus and :meth:`BusModel.schedule` turns the planned samples
into the times their frames go out, measured on the firmware's clock (the host's): the
plant node of :mod:`tflm_codegen.firmware_sim.hil.plant_node` paces its sends by it.

Conventions: sample k of the sensor node is nominally sent at k T (1 + drift_ppm 1e-6) (a
positive drift: the sensor node's clock is slow, its samples come further apart than the
firmware's timer ticks), plus a jitter drawn uniformly from ±``jitter_us``. Each frame is
lost with probability ``loss``; a frame that is not lost goes out a second time T/4 later
with probability ``duplicates``; with probability ``reorder`` a sample's frames go out
just after the next sample's. Draws come from ``numpy.random.default_rng(seed)``, so a
model and a seed give the same schedule on every run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tflm_codegen.errors import ConfigError

if TYPE_CHECKING:   # numpy is imported by schedule: the CLI reads the defaults without it
    import can

__all__ = ["DEFAULT_BUS", "BusModel", "ScheduledFrame"]

_REORDER_GAP = 50e-6
"""A reordered sample's frames follow the next sample's by this much, s."""


@dataclass(frozen=True)
class ScheduledFrame:
    """One frame of the paced loop: sent ``time`` s after the run's start (firmware clock)."""

    time: float
    sample: int
    frame: can.Message


@dataclass(frozen=True)
class BusModel:
    """Drift, jitter, loss, duplication and reordering of the sensor node's frames.

    Attributes
    ----------
    drift_ppm : float
        Relative rate of the sensor node's clock against the firmware's: its samples come
        T (1 + drift_ppm 1e-6) apart on the firmware's clock (|drift| <= 10,000 ppm).
    jitter_us : float
        Half-width of the uniform send jitter, µs (0 .. 10 T).
    loss, duplicates, reorder : float
        Probability per frame of being lost, per frame of going out twice, per sample of
        going out after the next sample (each 0 .. 0.5).
    seed : int
        Seed of the draws.
    """

    drift_ppm: float = 0.0
    jitter_us: float = 0.0
    loss: float = 0.0
    duplicates: float = 0.0
    reorder: float = 0.0
    seed: int = 0

    def check(self, sample_time: float) -> None:
        """Raise :class:`ConfigError` naming the option that is out of its range."""
        limits = (("--drift-ppm", abs(self.drift_ppm), 10_000.0, "-10000..10000 ppm"),
                  ("--jitter-us", self.jitter_us, 10 * sample_time * 1e6,
                   f"0..{10 * sample_time * 1e6:g} µs (10 sample times)"),
                  ("--loss", self.loss, 0.5, "a probability 0..0.5"),
                  ("--duplicates", self.duplicates, 0.5, "a probability 0..0.5"),
                  ("--reorder", self.reorder, 0.5, "a probability 0..0.5"))
        for option, value, limit, allowed in limits:
            if not 0.0 <= value <= limit:
                raise ConfigError(option, f"{value:g} is out of range", f"{allowed} is allowed")

    def describe(self) -> str:
        """One line for the summary, e.g. ``drift +100 ppm, jitter ±300 µs, loss 1 %``."""
        return (f"drift {self.drift_ppm:+g} ppm, jitter ±{self.jitter_us:g} µs, loss "
                f"{100 * self.loss:g} %, duplicates {100 * self.duplicates:g} %, reorder "
                f"{100 * self.reorder:g} % (seed {self.seed})")

    def schedule(self, frames: Sequence[Sequence[can.Message]], sample_time: float
                 ) -> list[ScheduledFrame]:
        """The sends of the samples' frames (``frames[k]``: sample k's, in order), by time.

        Returns
        -------
        list of ScheduledFrame
            Sorted by ``time`` (ties keep the order of sample and frame); lost frames are
            absent, duplicated ones appear twice.
        """
        import numpy as np

        rng = np.random.default_rng(self.seed)
        steps = len(frames)
        nominal = np.arange(steps) * sample_time * (1.0 + self.drift_ppm * 1e-6)
        times = nominal + rng.uniform(-1.0, 1.0, steps) * self.jitter_us * 1e-6
        late = rng.random(steps) < self.reorder
        for i in np.flatnonzero(late[:-1]):
            times[i] = max(times[i], times[i + 1] + _REORDER_GAP)
        sends = []
        for k, sample_frames in enumerate(frames):
            for frame in sample_frames:
                if rng.random() < self.loss:
                    continue
                sends.append(ScheduledFrame(float(times[k]), k, frame))
                if rng.random() < self.duplicates:
                    sends.append(ScheduledFrame(float(times[k]) + sample_time / 4, k, frame))
        return sorted(sends, key=lambda send: send.time)


DEFAULT_BUS = BusModel(drift_ppm=50.0, jitter_us=100.0)
"""The bus of a realtime run unless told otherwise: two crystals 50 ppm apart and 100 µs of
send jitter, no loss (a healthy bus)."""

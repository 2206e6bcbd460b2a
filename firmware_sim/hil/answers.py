"""Which sample an estimate set answers, from its content.

The firmware's estimate frames carry, as their alive counter, the ``SensorCounter`` of the
sample they answer (x̂[k+1] after sample k; see :mod:`tflm_codegen.can.layout`), and every
frame of one set carries the same counter. :class:`AnswerBook` assembles the frames of a
set (they go out back to back) and maps its 4-bit counter to a sample index k:

* **in sequence** (``max_lag`` > 0, the realtime runs): the firmware answers its samples
  one after the other (an update or a prediction answers the sample after the one it
  answered last), so a set whose counter is the last answered sample's + 1 answers that
  sample + 1, however far behind the bus it comes (a firmware task held up for 20 samples
  answers them all afterwards), unless that is more than ``max_lag`` samples behind the
  latest sample on the bus; a set that says it restarted (``restarted``) answers a sample
  the firmware had: the latest one on the bus with its counter after the last answered
  one (the restarted sample may lie up to 15 behind the bus when the task was held up);
* **by the bus** otherwise: the answer lies at most 8 samples after or 7 before the latest
  sample on the bus (a prediction for a sample that never came can run ahead of it), so

      k = j + d  if d <= 8,  else  j - (16 - d),    d = (counter - counter_j) mod 16,

  with j that latest sample and counter_j its frame's counter (a restart, the first answer
  of a firmware started again, every lockstep answer).

Nothing depends on arrival times, so a realtime run is scored by content, not by when the
answers came.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from tflm_codegen.can.e2e import COUNTER_MODULUS

__all__ = ["AnswerBook", "CompletedSet"]

Part = TypeVar("Part")

_AHEAD = COUNTER_MODULUS // 2
"""Counter differences up to this are ahead of the latest sample on the bus, larger behind."""


@dataclass(frozen=True)
class CompletedSet(Generic[Part]):
    """A complete estimate set: the sample it answers, its parts (one per frame, in frame
    name order; None for a frame that failed its check) and when its last frame came (bus
    timestamp, s)."""

    sample: int
    parts: tuple[Part | None, ...]
    stamp: float

    @property
    def rejected(self) -> bool:
        """A frame of the set failed its check: the set carries no estimate."""
        return any(part is None for part in self.parts)


@dataclass
class AnswerBook(Generic[Part]):
    """Assembles estimate sets and maps them to samples (see the module doc).

    Parameters
    ----------
    frames : frozenset of str
        Names of the estimate frames of one set.
    max_lag : int
        How far behind the latest sample on the bus an answer in sequence may be (0: every
        set is mapped by the bus).
    restarted : callable or None
        ``restarted(parts) -> bool``: the set answers a sample the firmware restarted at
        (mapped by the bus).
    """

    frames: frozenset[str]
    max_lag: int = 0
    restarted: Callable[[tuple[Part | None, ...]], bool] | None = None
    _latest: tuple[int, int] | None = None
    _answered: tuple[int, int] | None = None
    _counter: int | None = None
    _parts: dict[str, Part | None] = field(default_factory=dict)

    def on_sensor(self, sample: int, counter: int) -> None:
        """Sample ``sample``'s sensor frame, with alive counter ``counter``, is on the bus."""
        if self._latest is None or sample >= self._latest[0]:
            self._latest = (sample, counter)

    def sample_of(self, counter: int, restarted: bool = False) -> int | None:
        """The sample an answer with ``counter`` belongs to (None before any sensor frame);
        ``restarted``: the answer is a restart's (see the module doc)."""
        if self._latest is None:
            return None
        latest, latest_counter = self._latest
        if self._answered is not None and self.max_lag > 0:
            last, last_counter = self._answered
            if not restarted and (counter == (last_counter + 1) % COUNTER_MODULUS
                                  and latest - (last + 1) <= self.max_lag):
                return last + 1
            if restarted:
                behind = latest - (latest_counter - counter) % COUNTER_MODULUS
                if behind > last:
                    return behind
        delta = (counter - latest_counter) % COUNTER_MODULUS
        return latest + delta if delta <= _AHEAD else latest - (COUNTER_MODULUS - delta)

    def add(self, name: str, counter: int, part: Part | None, stamp: float
            ) -> CompletedSet[Part] | None:
        """One estimate frame (``part`` None: it failed its check); the set it completes.

        A frame with another counter than the set being assembled starts a new set (the
        firmware sends a set's frames back to back, so the old one will not complete).
        """
        if counter != self._counter:
            self._counter, self._parts = counter, {}
        if part is not None or name not in self._parts:   # a bad copy spoils no good frame
            self._parts[name] = part
        if set(self._parts) != self.frames:
            return None
        parts = tuple(self._parts[n] for n in sorted(self.frames))
        restarted = self.restarted is not None and self.restarted(parts)
        sample = self.sample_of(counter, restarted)
        self._counter, self._parts = None, {}
        if sample is None:
            return None
        self._answered = (sample, counter)
        return CompletedSet(sample, parts, stamp)

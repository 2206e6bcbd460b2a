"""Which sample an estimate set answers, from its content.

The firmware's estimate frames carry, as their alive counter, the ``SensorCounter`` of the
sample they answer (x̂[k+1] after sample k; see :mod:`tflm_codegen.can.layout`), and every
frame of one set carries the same counter. :class:`AnswerBook` assembles the frames of a
set (they go out back to back) and maps its 4-bit counter to a sample index k:

* **in sequence** (``in_sequence``, the realtime runs): the firmware answers its samples
  one after the other (an update or a prediction answers the sample after the one it
  answered last), so a set whose counter is the last answered sample's + 1 answers that
  sample + 1, however far behind the bus it comes: a firmware task held up for 20 samples
  answers them all afterwards, and a plant node held up sends its late samples in a burst
  (60 in 8 ms on a loaded host) long before the firmware has read them. The sequence
  starts over at three points only:

  - the first answer of the run answers the oldest sample with its counter (the firmware
    listens from before the first sensor frame and takes its samples in order), not the
    one nearest the latest on the bus, which a firmware that started late lies 8 or more
    behind;
  - a set that says it restarted (``restarted``) answers a sample the firmware had: the
    latest one on the bus with its counter after the last answered one (the restarted
    sample may lie up to 15 behind the bus when the task was held up);
  - after :meth:`AnswerBook.on_firmware_start` (a status frame of a firmware that started
    again), the next set answers the oldest sample with its counter from 7 before the
    latest one on the bus when that status came;

  a set whose counter skips ahead (sets lost on the way) answers the next sample after
  the last answered one with that counter;
* **by the bus** otherwise (lockstep): the answer lies at most 8 samples after or 7 before
  the latest sample on the bus (a prediction for a sample that never came can run ahead
  of it), so

      k = j + d  if d <= 8,  else  j - (16 - d),    d = (counter - counter_j) mod 16,

  with j that latest sample and counter_j its frame's counter.

Nothing depends on arrival times, so a realtime run is scored by content, not by when the
answers came. (The latest sample on the bus alone misplaced the answers of realtime runs on
a loaded host by 16 samples, when the firmware's first answer came 8 behind it or a burst of
the plant node ran 77 ahead of the firmware: ILO 23 % and 51 % where the firmware's
estimates, matched to the samples by their slider position, were right.)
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
    in_sequence : bool
        Answers in sequence (realtime runs); False: every set is placed by the bus.
    restarted : callable or None
        ``restarted(parts) -> bool``: the set answers a sample the firmware restarted at
        (mapped by the bus).
    """

    frames: frozenset[str]
    in_sequence: bool = False
    restarted: Callable[[tuple[Part | None, ...]], bool] | None = None
    _latest: tuple[int, int] | None = None
    _answered: tuple[int, int] | None = None
    _floor: int = 0
    _counter: int | None = None
    _parts: dict[str, Part | None] = field(default_factory=dict)

    def on_sensor(self, sample: int, counter: int) -> None:
        """Sample ``sample``'s sensor frame, with alive counter ``counter``, is on the bus."""
        if self._latest is None or sample >= self._latest[0]:
            self._latest = (sample, counter)

    def on_firmware_start(self) -> None:
        """A firmware started (again) after answers of another: in sequence, its first
        answer starts the sequence over (see the module doc); before any answer, and by
        the bus, nothing changes."""
        if self.in_sequence and self._answered is not None:
            self._answered = None
            self._floor = self._latest[0] - (COUNTER_MODULUS // 2 - 1) if self._latest else 0

    def sample_of(self, counter: int, restarted: bool = False) -> int | None:
        """The sample an answer with ``counter`` belongs to (None before any sensor frame);
        ``restarted``: the answer is a restart's (see the module doc)."""
        if self._latest is None:
            return None
        latest, latest_counter = self._latest
        if self.in_sequence:
            if self._answered is None:        # the sensor counter steps by 1 per sample
                floor_counter = latest_counter - (latest - self._floor)
                return self._floor + (counter - floor_counter) % COUNTER_MODULUS
            last, last_counter = self._answered
            if restarted:
                behind = latest - (latest_counter - counter) % COUNTER_MODULUS
                if behind > last:
                    return behind
            elif counter != last_counter:
                return last + 1 + (counter - last_counter - 1) % COUNTER_MODULUS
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

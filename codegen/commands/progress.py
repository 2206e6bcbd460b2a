"""Progress of the long-running commands (``tune``, ``report``, ``hil``, ``identify``) on stderr.

One display for all of them, drawn by tqdm (imported when a run starts, not when
``--help`` is printed):

* :class:`Bar`, a task of known size (generations, simulations, samples). On a terminal, one
  tqdm bar redrawn in place: ``done/total``, elapsed time and ETA. Off a terminal (a pipe, a
  CI log), plain lines without carriage returns or escape codes, each with ``done/total``
  and the ETA (tqdm's own formatting, :meth:`tqdm.tqdm.format_meter`): a line when another
  tenth of the task is done or :data:`PLAIN_INTERVAL_S` have passed, never two within
  :data:`MIN_GAP_S`. Neither shows anything for a task shorter than :data:`DELAY_S`. The
  final line (:meth:`Bar.close`) is written in both cases.
* :class:`Counter`, a ``progress(done, total)`` callback (the shape the runs take) that
  draws a :class:`Bar` and ends it with ``label: total unit in t s``.
* :class:`Phases`, a ``progress(what, done, total)`` callback: one :class:`Counter` per
  phase of a run (levels simulated, then scored).
* :func:`stage`, one finished line naming a step whose size is not known (generate, build,
  boot).

Every line starts with the command's label, so that the ``error:`` line of a failed run is
still the last one. Standard output is not touched.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any, TextIO

__all__ = ["DELAY_S", "MIN_GAP_S", "PLAIN_INTERVAL_S", "Bar", "Counter", "Phases", "stage"]

DELAY_S = 2.0
"""Nothing is shown of a task before it has run this long, s."""
PLAIN_INTERVAL_S = 10.0
"""Off a terminal, the longest gap between two lines of a task still running, s."""
MIN_GAP_S = 1.0
"""Off a terminal, the shortest gap between two lines of a task, s."""

_TTY_FORMAT = ("{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} {unit} "
               "[{elapsed}<{remaining}{postfix}]")
_PLAIN_FORMAT = "{desc}: {n_fmt}/{total_fmt} {unit} ({percentage:.0f} %), {elapsed} elapsed, " \
                "ETA {remaining}{postfix}"


def _columns(stream: TextIO) -> int:
    """Columns of the terminal ``stream`` is (0 when it does not say)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


def stage(stream: TextIO | None, label: str, text: str) -> None:
    """``label: text`` as one finished line on ``stream`` (None: nothing)."""
    if stream is not None:
        stream.write(f"{label}: {text}\n")
        stream.flush()


class Bar:
    """Progress of a task of ``total`` steps on ``stream`` (stderr).

    Parameters
    ----------
    stream : TextIO or None
        Where to write; None writes nothing. A terminal (``isatty()``) gets a tqdm bar.
    label : str
        Starts every line (``tune run 1/3 seed 7``).
    total : int
        Steps of the task (``update(total)`` is done).
    unit : str
        What a step is (``generations``, ``simulations``, ``samples``).
    delay : float, optional
        Seconds before anything is shown (default :data:`DELAY_S`).
    clock : callable
        Seconds, monotonic (tests pass a fake one; the terminal bar keeps tqdm's own).

    Examples
    --------
    >>> import io
    >>> log = io.StringIO()
    >>> bar = Bar(log, "demo", 4, "steps", delay=0.0, clock=iter(range(0, 40, 5)).__next__)
    >>> for done in range(1, 5):
    ...     bar.update(done)
    >>> bar.close("demo: done")
    >>> print(log.getvalue(), end="")
    demo: 1/4 steps (25 %), 00:05 elapsed, ETA 00:15
    demo: 2/4 steps (50 %), 00:10 elapsed, ETA 00:10
    demo: 3/4 steps (75 %), 00:15 elapsed, ETA 00:05
    demo: done
    """

    def __init__(self, stream: TextIO | None, label: str, total: int, unit: str, *,
                 delay: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._stream = stream
        self._label, self._unit = label, unit
        self._total = max(1, total)
        self._delay = DELAY_S if delay is None else delay
        self._clock = clock
        self._start = clock()
        self._done = 0
        self._last_line: float | None = None
        self._last_tenth = 0
        self._tqdm: Any = None
        if stream is not None and stream.isatty():
            from tqdm import tqdm

            sized = _columns(stream) > 0        # a pty of size 0 x 0 (script) draws nothing
            self._tqdm = tqdm(total=self._total, desc=label, unit=unit, file=stream,
                              delay=self._delay, mininterval=0.2, leave=False, dynamic_ncols=sized,
                              ncols=None if sized else 80, nrows=None if sized else 24,
                              bar_format=_TTY_FORMAT)

    def update(self, done: int, status: str = "") -> None:
        """``done`` steps of ``total`` are finished; ``status`` follows the counts."""
        self._done = min(done, self._total)
        if self._tqdm is not None:
            self._tqdm.set_postfix_str(status, refresh=False)
            self._tqdm.update(self._done - self._tqdm.n)
        elif self._stream is not None:
            now = self._clock()
            if self._due(now):
                self._write(self._plain(status, now - self._start))

    @property
    def elapsed(self) -> float:
        """Seconds since the bar was made."""
        return self._clock() - self._start

    def close(self, final: str | None = None) -> None:
        """Clear the bar and write ``final`` (a whole line, label included) if given."""
        self._end()
        if final is not None and self._stream is not None:
            self._write(final)

    def abort(self) -> None:
        """Clear the bar without a final line (an error message follows)."""
        self._end()

    def _end(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()
            self._tqdm = None

    def _due(self, now: float) -> bool:
        """Off a terminal: is a line due now? (After ``delay``; a new tenth or
        :data:`PLAIN_INTERVAL_S` since the last line; never within :data:`MIN_GAP_S`.)"""
        if now - self._start < self._delay or self._done >= self._total:
            return False
        tenth = 10 * self._done // self._total
        if self._last_line is None:
            due = True
        elif now - self._last_line < MIN_GAP_S:
            due = False
        else:
            due = tenth > self._last_tenth or now - self._last_line >= PLAIN_INTERVAL_S
        if due:
            self._last_line, self._last_tenth = now, tenth
        return due

    def _plain(self, status: str, elapsed: float) -> str:
        from tqdm import tqdm

        return tqdm.format_meter(self._done, self._total, elapsed,
                                 prefix=self._label, unit=self._unit,
                                 bar_format=_PLAIN_FORMAT, postfix=status or None)

    def _write(self, line: str) -> None:
        assert self._stream is not None
        self._stream.write(line + "\n")
        self._stream.flush()


class Counter:
    """A ``progress(done, total)`` callback drawing a :class:`Bar` made at its first call.

    The bar ends with the line ``label: total unit in t s`` when ``done`` reaches
    ``total``. As a context manager it ends a bar still running when the block exits: with
    that line when the block finishes, without it when an exception leaves the block.
    """

    def __init__(self, stream: TextIO | None, label: str, unit: str) -> None:
        self._stream, self._label, self._unit = stream, label, unit
        self._bar: Bar | None = None
        self._total = 0

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None and done < total:
            self._bar, self._total = Bar(self._stream, self._label, total, self._unit), total
        if self._bar is not None:
            self._bar.update(done)
            if done >= total:
                self.end()

    def __enter__(self) -> Counter:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: object) -> None:
        self.end(kind is None)

    def end(self, finished: bool = True) -> None:
        """End the bar, with its final line if ``finished`` (nothing if none was made)."""
        if self._bar is not None and finished:
            self._bar.close(f"{self._label}: {self._total} {self._unit} in "
                            f"{self._bar.elapsed:.1f} s")
        elif self._bar is not None:
            self._bar.abort()
        self._bar = None


class Phases:
    """A ``progress(what, done, total)`` callback: a :class:`Counter` labelled
    ``label: what`` per phase, the previous one ended when ``what`` changes.

    As a context manager it ends the current phase as :class:`Counter` does.
    """

    def __init__(self, stream: TextIO | None, label: str, unit: str) -> None:
        self._stream, self._label, self._unit = stream, label, unit
        self._what: str | None = None
        self._counter: Counter | None = None

    def __call__(self, what: str, done: int, total: int) -> None:
        if what != self._what:
            if self._counter is not None:
                self._counter.end()
            self._what = what
            self._counter = Counter(self._stream, f"{self._label}: {what}", self._unit)
        assert self._counter is not None
        self._counter(done, total)

    def __enter__(self) -> Phases:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: object) -> None:
        if self._counter is not None:
            self._counter.end(kind is None)

"""The progress display of the long runs (:mod:`tflm_codegen.commands.progress`), on and off
a terminal, and through ``tune`` and ``hil`` as a user runs them (issue 17, item 4)."""

from __future__ import annotations

import io
import itertools
import os
import re
import select
import time

import pytest

from tflm_codegen.commands import progress
from tflm_codegen.commands.progress import Bar, Counter, Phases, stage

_ETA = re.compile(r"ETA (\d\d:\d\d|\?)")


class _Clock:
    """A monotonic clock the test moves."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class _Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _plain_run(total: int, seconds_per_step: float, delay: float = 0.0
               ) -> tuple[list[str], list[float]]:
    """Lines of a plain (not a terminal) bar over ``total`` steps, and when each came."""
    clock, stream, times = _Clock(), io.StringIO(), []
    bar = Bar(stream, "job", total, "steps", delay=delay, clock=clock)
    for done in range(1, total + 1):
        clock.now += seconds_per_step
        before = stream.getvalue().count("\n")
        bar.update(done, "best 1.0")
        if stream.getvalue().count("\n") > before:
            times.append(clock.now - 100.0)
    bar.close("job: done")
    return stream.getvalue().splitlines(), times


def test_plain_lines_carry_counts_and_eta_without_control_codes() -> None:
    lines, _ = _plain_run(50, 1.0)
    text = "\n".join(lines)
    assert "\r" not in text and "\x1b" not in text
    assert lines[-1] == "job: done"
    for line in lines[:-1]:
        assert line.startswith("job: ") and _ETA.search(line), line
        assert re.search(r" (\d+)/50 steps \(\d+ %\)", line) and line.endswith(", best 1.0")
    assert lines[0] == "job: 1/50 steps (2 %), 00:01 elapsed, ETA 00:49, best 1.0"


def test_plain_lines_come_at_a_bounded_rate() -> None:
    """Fast steps: a line per tenth at most, never two within MIN_GAP_S; slow steps: one at
    least every PLAIN_INTERVAL_S (and still at most one per MIN_GAP_S)."""
    lines, times = _plain_run(10_000, 0.001)              # 10 s in all
    assert len(lines) - 1 <= 11 and len(times) == len(lines) - 1
    assert all(b - a >= progress.MIN_GAP_S for a, b in itertools.pairwise(times))
    lines, times = _plain_run(1000, 0.2)                   # 200 s, a tenth every 20 s
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert max(gaps) <= progress.PLAIN_INTERVAL_S + 0.2 and min(gaps) >= progress.MIN_GAP_S
    assert len(times) <= 200 / progress.PLAIN_INTERVAL_S + 11


def test_nothing_shows_before_the_delay_but_the_final_line() -> None:
    lines, _ = _plain_run(20, 0.05, delay=2.0)              # 1 s in all
    assert lines == ["job: done"]
    lines, times = _plain_run(40, 0.1, delay=2.0)           # 4 s in all
    assert times and times[0] >= 2.0 and lines[-1] == "job: done"


def test_a_terminal_gets_one_bar_redrawn_in_place_with_an_eta() -> None:
    stream = _Terminal()
    bar = Bar(stream, "job", 4, "steps", delay=0.0)
    for done in range(1, 5):
        time.sleep(0.25)                                   # past tqdm's mininterval
        bar.update(done, "stall 1/3")
    bar.close("job: done")
    text = stream.getvalue()
    drawn = [d for d in text.split("\r") if d.strip() and not d.startswith("job: done")]
    assert len(drawn) >= 3 and "\n" not in "".join(drawn), text      # redrawn, one line
    assert drawn[0].endswith("| 0/4 steps [00:00<?]"), drawn     # drawn at once (delay 0)
    assert all(re.search(r"\| \d/4 steps \[\d\d:\d\d<\d\d:\d\d, stall 1/3\]$", d)
               for d in drawn[1:]), drawn
    assert re.search(r"\| 3/4 steps \[00:00<00:00", text)
    assert text.endswith("\rjob: done\n")                  # the bar cleared, then the line


def test_a_pseudo_terminal_without_a_size_still_gets_the_bar() -> None:
    """``script`` and some CI runners give a pty of 0 x 0: tqdm alone would draw nothing."""
    master, slave = os.openpty()
    try:
        with os.fdopen(slave, "w", closefd=True) as stream:
            assert stream.isatty() and os.get_terminal_size(slave).columns == 0
            bar = Bar(stream, "job", 3, "steps", delay=0.0)
            for done in range(1, 4):
                time.sleep(0.25)
                bar.update(done)
            bar.close("job: done")
        out = b""
        while select.select([master], [], [], 0.2)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
    finally:
        os.close(master)
    text = out.decode()
    assert re.search(r"job: +\d+%\|.*\| 2/3 steps \[\d\d:\d\d<\d\d:\d\d\]", text), text


def test_counter_ends_with_a_line_and_an_error_clears_it() -> None:
    stream = io.StringIO()
    with Counter(stream, "hil x", "samples") as count:
        for done in range(0, 11):
            count(done, 10)
    assert re.fullmatch(r"hil x: 10 samples in \d+\.\d s\n", stream.getvalue())
    stream = io.StringIO()
    with pytest.raises(RuntimeError), Counter(stream, "hil x", "samples") as count:
        count(3, 10)
        raise RuntimeError
    assert stream.getvalue() == ""


def test_phases_end_one_counter_before_the_next(monkeypatch) -> None:
    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    stream = io.StringIO()
    with Phases(stream, "report: maps", "levels") as count:
        for what in ("simulated", "scored"):
            for done in range(0, 4):
                count(what, done, 3)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("report: maps: simulated: 0/3 levels") and _ETA.search(lines[0])
    ends = [i for i, line in enumerate(lines) if re.fullmatch(
        r"report: maps: (simulated|scored): 3 levels in \d+\.\d s", line)]
    assert len(ends) == 2 and lines[ends[0] + 1].startswith("report: maps: scored: 0/3")
    assert ends[1] == len(lines) - 1


def test_stage_is_one_line_and_none_writes_nothing() -> None:
    stream = io.StringIO()
    stage(stream, "hil vcan lockstep", "generating the firmware")
    stage(None, "hil", "ignored")
    assert stream.getvalue() == "hil vcan lockstep: generating the firmware\n"


def test_tune_shows_generations_of_the_budget_not_the_stall_counter(monkeypatch) -> None:
    """The bar counts generations of ``max_generations`` (a line per tenth here); the stall
    counter is text beside it (the old bar was the stall counter and emptied on every
    improvement)."""
    from tflm_codegen.commands.tune import _GenerationProgress

    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    monkeypatch.setattr(progress, "MIN_GAP_S", 0.0)
    stream = io.StringIO()
    bar = _GenerationProgress(stream, "tune run 1/1 seed 3", 40, 5)
    for generation, best in enumerate([5.0, 4.0, 4.0, 4.0, 3.0, 3.0, 2.0]):
        bar(generation, best)
    lines = stream.getvalue().splitlines()
    assert [line.split(" elapsed")[0] for line in lines] == [
        "tune run 1/1 seed 3: 0/40 generations (0 %), 00:00",
        "tune run 1/1 seed 3: 4/40 generations (10 %), 00:00"]
    assert lines[0].endswith(", stall 0/5, best J 5.0000e+00") and _ETA.search(lines[0])
    assert lines[1].endswith(", stall 0/5, best J 3.0000e+00") and _ETA.search(lines[1])
    bar(7, 2.0)
    bar(8, 2.0)
    bar(12, 2.0)                                           # a tenth further: 30 %
    assert stream.getvalue().splitlines()[-1].endswith(", stall 3/5, best J 2.0000e+00")

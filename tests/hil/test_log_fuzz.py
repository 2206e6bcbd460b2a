"""A seeded mutation fuzzer over bus logs: ``replay`` and ``identify`` of a hostile log give
one line, never a traceback, and write nothing when they refuse (issue 19).

From a short inproc hil run of the shipped example (its bus log and firmware folder),
:data:`MUTANTS` logs are drawn with :data:`SEED` (``TFLM_FUZZ_SEED`` and
``TFLM_FUZZ_MUTANTS_LOGS`` override them to explore), in the formats python-can reads: the
candump ``-L`` text with one to three edits of its lines or fields (a hostile timestamp,
channel, identifier or payload, a line deleted, doubled, swapped, cut or replaced by junk,
a character inserted or deleted), or the same frames as ``.asc``, ``.csv``, ``.trc``,
``.blf``, ``.db`` or ``.log.gz`` with bytes flipped, cut off or appended. Each goes through
``tflm-codegen replay`` (the firmware folder of the run) and ``tflm-codegen identify`` (the
run's config) as a user runs them (the CLI's ``main``, in this process), and

* neither raises (no traceback); replay exits 0 or 2, identify 0, 1 (a value not
  identified: a 0.6 s run does not pin them all) or 2;
* a refusal prints exactly one ``error:`` line on stderr (besides ``warning:`` lines), and
  nothing is written on a refusal or an exit 1.
"""

from __future__ import annotations

import contextlib
import gzip
import io
import os
import random
from pathlib import Path

import can
import pytest

from helpers.cli_runs import assert_one_line_refusal, run_quiet
from tflm_codegen.cli import main
from tflm_codegen.firmware_sim.hil.bus_log import log_writer

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
SEED = int(os.environ.get("TFLM_FUZZ_SEED", "20261222"))
MUTANTS = int(os.environ.get("TFLM_FUZZ_MUTANTS_LOGS", "100"))
STEPS = 600

STAMPS = ("nan", "inf", "-inf", "-1", "1e300", "", "abc", "1e-300", "0", "99999999999.0",
          "1.5.5", "-0")
CHANNELS = ("", "vcan1", "can0", "0", "x" * 40, "vcan0 vcan0")
IDS = ("FFFFFFFFF", "800", "7FF", "ZZZ", "", "100100100", "1FFFFFFF", "20000000", "-1",
       "100#")
PAYLOADS = ("", "0", "ZZ", "00" * 9, "00" * 65, "R", "#1" + "00" * 64, "#1" + "00" * 65,
            "##", "#F" + "00" * 8, "ABC", "00" * 8 + "#")
JUNK = ("", "(", ")", "garbage", "(1.0)", "(1.0) vcan0", "(1.0) vcan0 100", "\x00\xff",
        "# comment", "(1.0) vcan0 100#0011 R T extra")
BINARY = (".asc", ".csv", ".trc", ".blf", ".db", ".log.gz")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[Path, list[str], dict[str, bytes]]:
    """The run's folder, its candump lines, and its frames in each of :data:`BINARY` (written
    once: the ASC header carries the time it was written)."""
    work = tmp_path_factory.mktemp("log_fuzz")
    out = work / "hil"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["hil", str(EXAMPLE), "--lane", "inproc", "--steps", str(STEPS),
                     "--out", str(out), "--exit-zero"]) == 0
    log = out / "bus.log"
    frames = list(can.LogReader(log))
    formats = {}
    for suffix in BINARY:
        path = work / f"base{suffix}"
        writer = log_writer(path)
        for msg in frames:
            writer.on_message_received(msg)
        writer.stop()
        formats[suffix] = path.read_bytes()
    return out, log.read_text().splitlines(keepends=True), formats


def _edit_line(line: str, rng: random.Random) -> str:
    """One field of a candump line replaced by a hostile value."""
    try:
        stamp, channel, frame = line.rstrip("\n").split(" ", 2)
        ident, data = frame.split("#", 1)
    except ValueError:
        return rng.choice(JUNK) + "\n"
    field = rng.randrange(4)
    if field == 0:
        stamp = f"({rng.choice(STAMPS)})"
    elif field == 1:
        channel = rng.choice(CHANNELS)
    elif field == 2:
        ident = rng.choice(IDS)
    else:
        data = rng.choice(PAYLOADS) if rng.random() < 0.6 else "".join(
            rng.choice("0123456789ABCDEFG") for _ in range(rng.randrange(20)))
    return f"{stamp} {channel} {ident}#{data}\n"


def _mutate_lines(lines: list[str], rng: random.Random) -> list[str]:
    lines = list(lines)
    at = rng.randrange(len(lines))
    kind = rng.randrange(7)
    if kind == 0:
        lines[at] = _edit_line(lines[at], rng)
    elif kind == 1:
        del lines[at]
    elif kind == 2:
        lines.insert(at, lines[at])
    elif kind == 3:
        other = rng.randrange(len(lines))
        lines[at], lines[other] = lines[other], lines[at]
    elif kind == 4:
        lines[at] = lines[at][:rng.randrange(len(lines[at]))] + "\n"
    elif kind == 5:
        lines[at] = rng.choice(JUNK) + "\n"
    else:
        text = lines[at]
        where = rng.randrange(len(text))
        lines[at] = (text[:where] + rng.choice("()#.: \t-x0F") + text[where:]
                     if rng.random() < 0.5 else text[:where] + text[where + 1:])
    return lines


def _binary(base: bytes, rng: random.Random) -> bytes:
    """A log in another format, its bytes flipped, cut or appended to."""
    data = bytearray(base)
    for _ in range(rng.randint(1, 3)):
        kind = rng.randrange(3)
        if kind == 0 and data:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            del data[rng.randrange(len(data) + 1):]
        else:
            data += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    return bytes(data)


def _mutants(lines: list[str], formats: dict[str, bytes], count: int,
             seed: int) -> list[tuple[str, bytes]]:
    """(file name, content) of each mutant log."""
    rng = random.Random(seed)
    mutants = []
    for i in range(count):
        if rng.random() < 0.7:
            edited = lines
            for _ in range(rng.randint(1, 3)):
                edited = _mutate_lines(edited, rng)
            content = "".join(edited).encode("utf-8", "surrogateescape")
            if rng.random() < 0.1:
                mutants.append((f"m{i}.log.gz", gzip.compress(content, mtime=0)))
            else:
                mutants.append((f"m{i}.log", content))
        else:
            suffix = rng.choice(BINARY)
            mutants.append((f"m{i}{suffix}", _binary(formats[suffix], rng)))
    return mutants


def test_hostile_logs_get_one_line_and_nothing_written(recorded, tmp_path: Path) -> None:
    out, lines, formats = recorded
    statuses: dict[str, list[int]] = {"replay": [], "identify": []}
    for i, (name, content) in enumerate(_mutants(lines, formats, MUTANTS, SEED)):
        log = tmp_path / name
        log.write_bytes(content)
        what = f"mutant {i} {name} (seed {SEED})"
        replayed = tmp_path / f"r{i}"
        status, err = run_quiet(["replay", str(out / "firmware"), str(log), "--out", str(replayed)])
        assert status in (0, 2), (what, err)
        if status == 2:
            assert_one_line_refusal(err, what, ("warning: ", "identify: "))
            assert not replayed.exists(), what
        statuses["replay"].append(status)
        identified = tmp_path / f"id{i}.yaml"
        status, err = run_quiet(["identify", str(EXAMPLE), str(log), "-o", str(identified)])
        assert status in (0, 1, 2), (what, err)
        if status == 2:
            assert_one_line_refusal(err, what, ("warning: ", "identify: "))
        if status != 0:
            assert not identified.exists(), what
        statuses["identify"].append(status)
        log.unlink()
    # the mutants reach the firmware too: some logs are replayed, some refused
    assert 0 < statuses["replay"].count(0) < MUTANTS, statuses["replay"]
    assert statuses["identify"].count(2) < MUTANTS, statuses["identify"]


@pytest.mark.parametrize("seed", [1, 2])
def test_mutants_are_reproducible(recorded, seed: int) -> None:
    _, lines, formats = recorded
    first = _mutants(lines, formats, 20, seed)
    assert first == _mutants(lines, formats, 20, seed)
    assert first != _mutants(lines, formats, 20, seed + 10)

"""``tflm-codegen hil`` and ``tflm-codegen replay`` on the command line (inproc lane).

A short inproc run writes its folder and prints the summary table; its bus log, replayed
offline through the host-built firmware, gives the same estimate frames byte for byte.
Bad input is one ``error:`` line with exit status 2 and nothing written; the uml lane
re-executes the command with ``--lane vcan`` (checked here without booting UML:
tests/hil/test_uml.py and tests/vcan cover the lane itself).
"""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import sys
from pathlib import Path

import can
import pytest

from tflm_codegen.cli import main
from tflm_codegen.commands import progress
from tflm_codegen.emit.output import MANIFEST
from tflm_codegen.firmware_sim.hil import run as hil_run
from tflm_codegen.firmware_sim.hil.modes import missing_log_package

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"
"""The paper's scenario: constant velocity after 0.25 s, so a long run leaves the CAN range."""
ESTIMATE_IDS = (0x200, 0x201)
MF4_READY = missing_log_package("bus.mf4") is None


def _estimate_frames(path: Path) -> list[tuple[int, bytes]]:
    return [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(path)
            if m.arbitration_id in ESTIMATE_IDS]


@pytest.fixture(scope="module")
def hil_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, str]:
    """The folder, stdout and stderr of a short run (progress shown from its start)."""
    out = tmp_path_factory.mktemp("cli") / "hil"
    capture, errors = io.StringIO(), io.StringIO()
    import contextlib

    with contextlib.redirect_stdout(capture), contextlib.redirect_stderr(errors), \
            pytest.MonkeyPatch.context() as patch:
        patch.setattr(progress, "DELAY_S", 0.0)
        assert main(["hil", str(EXAMPLE), "--lane", "inproc", "--steps", "400",
                     "--out", str(out)]) == 0
    return out, capture.getvalue(), errors.getvalue()


def test_hil_writes_the_folder_and_prints_the_summary(hil_folder) -> None:
    out, stdout, _ = hil_folder
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MANIFEST, "bus.log", "hil.csv", "summary.json", "fig5_slider_position.png",
         "fig6_slider_velocity.png", "fig7_vibration.png", "fig8_vibration_error.png",
         "firmware"])
    assert (out / "firmware" / "report.json").is_file()
    assert (out / "firmware" / MANIFEST).is_file()
    lines = stdout.splitlines()
    assert lines[0].startswith("hil run: tflm  lane inproc")
    assert "400 in" in lines[1] and "steps/s" in lines[1]
    assert lines[2].startswith("frames:    sent 400, received 840, rejected 0")
    # simulated time: no latency figure that looks measured (it printed "p50 0 µs")
    assert lines[3] == ("latency:   not measured (the inproc lane in lockstep runs in "
                        "simulated time)")
    assert json.loads((out / "summary.json").read_text())["latency"] is None
    assert any(line.startswith("  w(0.4 m)") for line in lines)
    assert lines[-1].startswith(f"wrote {out}")
    assert len(list(csv.DictReader((out / "hil.csv").open()))) == 400


def test_hil_progress_is_plain_lines_on_stderr_off_a_terminal(hil_folder) -> None:
    """Each step before the run, then the samples with done/total and an ETA, then the
    final line; no carriage return, no escape code; nothing of it on stdout."""
    _, stdout, stderr = hil_folder
    assert "\r" not in stderr and "\x1b" not in stderr
    lines = stderr.splitlines()
    assert lines[:2] == ["hil inproc lockstep: generating the firmware",
                         "hil inproc lockstep: building the firmware as a library and loading it"]
    counts = lines[2:-2]
    assert counts and all(re.fullmatch(r"hil inproc lockstep: \d+/400 samples \(\d+ %\), "
                                       r"\d\d:\d\d elapsed, ETA (\d\d:\d\d|\?)", line)
                          for line in counts), lines
    assert re.fullmatch(r"hil inproc lockstep: 400 samples in \d+\.\d s", lines[-2])
    assert lines[-1] == "hil inproc lockstep: writing the records and figures"
    assert "hil inproc lockstep" not in stdout and stdout.startswith("hil run: ")


def test_replay_gives_the_same_estimate_frames(hil_folder, capsys) -> None:
    out, _, _ = hil_folder
    assert main(["replay", str(out / "firmware"), str(out / "bus.log")]) == 0
    replayed = out / "bus-replay"
    assert _estimate_frames(replayed / "replay.log") == _estimate_frames(out / "bus.log")
    assert len(_estimate_frames(out / "bus.log")) == 800
    rows = list(csv.DictReader((replayed / "estimates.csv").open()))
    assert len(rows) == 400 and set(rows[0]) >= {"t_s", "sample_counter", "step",
                                                 "EstDeflection2"}
    assert [int(r["sample_counter"]) for r in rows[:20]] == [k % 16 for k in range(20)]
    assert {r["step"] for r in rows} == {"UPDATE"}
    printed = capsys.readouterr().out
    assert "replayed 400 input frames (event mode): ACCEPTED 400" in printed
    # a HIL folder with its replay folder in it may be run into again
    assert main(["replay", str(out / "firmware"), str(out / "bus.log"), "--mode",
                 "periodic", "--out", str(tmp := out.parent / "periodic")]) == 0
    assert (tmp / "replay.log").is_file()


@pytest.mark.parametrize("name", ["bus.log.gz", "bus.asc", "bus.mf4"])
def test_hil_writes_the_log_formats_replay_reads(hil_folder, capsys, tmp_path: Path,
                                                 name: str) -> None:
    """Each log format python-can has, recorded by hil and replayed: the same estimate
    frames. Without asammdf, ``.mf4`` is refused before the run with one line."""
    out, _, _ = hil_folder
    argv = ["hil", str(EXAMPLE), "--lane", "inproc", "--steps", "400", "--firmware",
            str(out / "firmware"), "--out", str(tmp_path / "run"), "--log", name]
    if name.endswith(".mf4") and missing_log_package(name) is not None:
        line = _error(capsys, argv)
        assert line == ("error: --log: writing bus.mf4 needs the optional package asammdf, "
                        "which is not installed (pip install asammdf); another format (.log, "
                        ".asc, .blf, .csv, .trc, .db) is allowed")
        assert not (tmp_path / "run").exists()
        return
    assert main(argv) == 0
    log = tmp_path / "run" / name
    assert main(["replay", str(out / "firmware"), str(log), "--out", str(tmp_path / "r")]) == 0
    assert _estimate_frames(tmp_path / "r" / "replay.log") == _estimate_frames(out / "bus.log")
    assert "replayed 400 input frames (event mode): ACCEPTED 400" in capsys.readouterr().out


def test_replay_refuses_another_configs_log_unless_asked(hil_folder, capsys,
                                                         tmp_path: Path) -> None:
    """The log's Status frames carry the first 32 bits of its firmware's config hash."""
    out, _, _ = hil_folder
    other = tmp_path / "other"
    assert main([str(PAPER), "-o", str(other)]) == 0
    capsys.readouterr()
    line = _error(capsys, ["replay", str(other), str(out / "bus.log"), "--out",
                           str(tmp_path / "r")])
    own = json.loads((other / "report.json").read_text())["config_hash"][:8]
    found = json.loads((out / "firmware" / "report.json").read_text())["config_hash"][:8]
    assert line == (f"error: {out / 'bus.log'}: its Status frames carry the config hash "
                    f"{found}, this config's is {own}; a log of firmware generated from this "
                    "config is allowed")
    assert not (tmp_path / "r").exists()
    assert main(["replay", str(other), str(out / "bus.log"), "--out", str(tmp_path / "r"),
                 "--any-config"]) == 0
    assert (tmp_path / "r" / "estimates.csv").is_file()


def test_replay_and_identify_keep_the_channel_asked(hil_folder, capsys,
                                                    tmp_path: Path) -> None:
    """A log of two buses: the second one's frames (bad CRCs, on vcan1) would be fed to the
    firmware as rejected inputs; ``--channel vcan0`` keeps the observer's bus."""
    out, _, _ = hil_folder
    mixed = []
    for line in (out / "bus.log").read_text().splitlines(keepends=True):
        mixed.append(line)
        if " 100#" in line:                        # a sensor frame, its CRC byte flipped
            crc = line.index("#") + 1
            mixed.append(line[:crc].replace(" vcan0 ", " vcan1 ")
                         + f"{int(line[crc:crc + 2], 16) ^ 0xFF:02X}" + line[crc + 2:])
    both = tmp_path / "two_buses.log"
    both.write_text("".join(mixed))
    assert main(["replay", str(out / "firmware"), str(both), "--out", str(tmp_path / "a")]) == 0
    assert "replayed 800 input frames" in capsys.readouterr().out
    assert main(["replay", str(out / "firmware"), str(both), "--out", str(tmp_path / "b"),
                 "--channel", "vcan0"]) == 0
    assert "replayed 400 input frames (event mode): ACCEPTED 400" in capsys.readouterr().out
    line = _error(capsys, ["replay", str(out / "firmware"), str(both), "--out",
                           str(tmp_path / "c"), "--channel", "can0"])
    assert line == (f"error: {both}: holds no frame on channel 'can0'; its channels (vcan0, "
                    "vcan1) are allowed")
    line = _error(capsys, ["identify", str(EXAMPLE), str(both), "-o",
                           str(tmp_path / "id.yaml"), "--channel", "can0"])
    assert "holds no frame on channel 'can0'" in line
    assert not (tmp_path / "c").exists() and not (tmp_path / "id.yaml").exists()


def _error(capsys, argv: list[str], progress: bool = False) -> str:
    """The one ``error:`` line of a refused command (after progress lines if ``progress``)."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert "Traceback" not in captured.err
    if progress:
        assert all(line.startswith("hil ") for line in lines[:-1]), captured.err
    else:
        assert len(lines) == 1, captured.err
    assert lines[-1].startswith("error: ") and captured.out == "", captured
    return lines[-1]


@pytest.mark.parametrize(("extra", "message"), [
    (["--lane", "can9"], "error: --lane: 'can9' is not allowed; one of vcan, uml, inproc"),
    (["--mode", "fast"], "error: --mode: 'fast' is not allowed; one of lockstep, realtime"),
    (["--steps", "0"], "error: --steps: 0 is not positive"),
    (["--steps", "ten"], "error: --steps: 'ten' is not an integer"),
    (["--steps", "2001"], "error: --steps: 2001 samples is more than the scenario has; "
                          "1..2000"),
    (["--log", "bus.mp3"], "error: --log: 'bus.mp3' is not a log file name"),
])
def test_bad_hil_arguments_are_one_line_errors(capsys, tmp_path: Path, extra: list[str],
                                               message: str) -> None:
    out = tmp_path / "hil"
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "inproc", "--out", str(out),
                           *extra])
    assert line.startswith(message), line
    assert not out.exists()


def test_an_uncreatable_folder_is_refused_before_the_run(capsys) -> None:
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "inproc", "--steps", "50",
                           "--out", "/proc/tflm-hil"])
    assert line.startswith("error: /proc/tflm-hil: cannot be created ("), line


def test_a_run_of_one_sample_at_rest_says_it_has_nothing_to_score(capsys,
                                                                  tmp_path: Path) -> None:
    """The truth is 0 at the first sample: the verdict says so (a ZeroDivisionError before)."""
    status = main(["hil", str(EXAMPLE), "--lane", "inproc", "--steps", "1",
                   "--out", str(tmp_path / "hil")])
    out = capsys.readouterr().out
    assert status == 1
    assert ("verdict:   FAILED: w(0.4 m): the truth is 0 over the scored rows, nothing to "
            "score") in out


def test_the_pil_lane_runs_lockstep_only(capsys, tmp_path: Path) -> None:
    out = tmp_path / "hil"
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "pil", "--mode", "realtime",
                           "--out", str(out)])
    assert line.startswith("error: --mode: realtime is not a mode of the pil lane; lockstep "
                           "is allowed"), line
    assert not out.exists()


def test_missing_config_and_foreign_folder(capsys, tmp_path: Path) -> None:
    line = _error(capsys, ["hil", str(tmp_path / "none.yaml"), "--lane", "inproc"])
    assert "none.yaml" in line
    foreign = tmp_path / "mine"
    (foreign / "firmware").mkdir(parents=True)
    (foreign / "notes.txt").write_text("keep me")
    (foreign / "firmware" / MANIFEST).write_text("not a manifest\n")
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "inproc", "--out", str(foreign)])
    assert line.startswith(f"error: --out: {foreign / 'firmware' / MANIFEST} is a file that "
                           "tflm-codegen did not write"), line
    (foreign / "firmware" / MANIFEST).unlink()
    (foreign / "hil.csv").write_text("my table")
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "inproc", "--out", str(foreign)])
    assert line.startswith(f"error: --out: {foreign / 'hil.csv'} is a file that "), line
    assert sorted(p.name for p in foreign.iterdir()) == ["firmware", "hil.csv", "notes.txt"]


def test_a_hil_run_keeps_the_files_beside_it(tmp_path: Path) -> None:
    out = tmp_path / "hil"
    (out / "bus-replay").mkdir(parents=True)
    (out / "bus-replay" / "estimates.csv").write_text("a replay's output")
    (out / "notes.txt").write_text("keep me")
    for _ in range(2):
        assert main(["hil", str(EXAMPLE), "--lane", "inproc", "--steps", "20",
                     "--out", str(out)]) == 0
    assert (out / "notes.txt").read_text() == "keep me"
    assert (out / "bus-replay" / "estimates.csv").read_text() == "a replay's output"
    assert (out / "summary.json").is_file()


def test_a_missing_channel_is_a_lane_error(capsys, tmp_path: Path) -> None:
    out = tmp_path / "hil"
    line = _error(capsys, ["hil", str(EXAMPLE), "--lane", "vcan", "--channel", "nosuchcan7",
                           "--out", str(out)], progress=True)    # after generate and build
    assert line.startswith("error: --channel: nosuchcan7 cannot be opened (")
    assert line.endswith("an existing, up vcan interface is allowed (native vcan, as root: "
                         "modprobe vcan; ip link add dev nosuchcan7 type vcan; ip link set up "
                         "nosuchcan7), or --lane uml (kernel SocketCAN inside User-Mode Linux) "
                         "or --lane inproc")
    assert not out.exists()


def test_values_outside_the_can_ranges_stop_the_run(capsys, tmp_path: Path) -> None:
    config = tmp_path / "long.yaml"
    config.write_text(PAPER.read_text().replace("duration: 2.5 ", "duration: 5.0 "))
    out = tmp_path / "hil"
    line = _error(capsys, ["hil", str(config), "--lane", "inproc", "--out", str(out)],
                  progress=True)
    assert line.startswith("error: sample 2925 (t = 2.925 s): Sensor frame:")
    assert "SliderPosition" in line and line.endswith("values inside the can.signals "
                                                       "ranges are allowed")
    assert not out.exists()


def test_bad_replay_arguments_are_one_line_errors(capsys, hil_folder, tmp_path: Path) -> None:
    out, _, _ = hil_folder
    line = _error(capsys, ["replay", str(tmp_path), str(out / "bus.log")])
    assert "is not a generated firmware folder" in line
    line = _error(capsys, ["replay", str(out / "firmware"), str(tmp_path / "none.log")])
    assert line.startswith("error: LOGFILE:") and "none.log is not a file" in line
    garbage = tmp_path / "garbage.blf"
    garbage.write_bytes(b"not a blf file at all")
    line = _error(capsys, ["replay", str(out / "firmware"), str(garbage)])
    assert "cannot be read as a bus log" in line
    only_output = tmp_path / "estimates_only.log"
    only_output.write_text("".join(line for line in (out / "bus.log").read_text().splitlines(
        keepends=True) if " 200#" in line))
    line = _error(capsys, ["replay", str(out / "firmware"), str(only_output)])
    assert "holds no frame for the observer" in line
    line = _error(capsys, ["replay", str(out / "firmware"), str(out / "bus.log"),
                           "--mode", "sometimes"])
    assert line.startswith("error: --mode: 'sometimes' is not allowed")
    assert not (tmp_path / "estimates_only-replay").exists()


def _with_first_stamp(log: Path, stamp: str, at: int) -> str:
    """The log's lines with the timestamp of its sensor frame ``at`` (0: the first) replaced
    by ``stamp`` (the observer's own frames are not replayed)."""
    lines = log.read_text().splitlines(keepends=True)
    line = [i for i, text in enumerate(lines) if " 100#" in text][at]
    lines[line] = f"({stamp})" + lines[line].split(")", 1)[1]
    return "".join(lines)


@pytest.mark.parametrize(("name", "content", "message"), [
    # (a traceback before each)
    ("nan.log", lambda log: _with_first_stamp(log, "nan", 0),
     "frame 1 has the timestamp nan; finite timestamps (s) are allowed"),
    ("inf.log", lambda log: _with_first_stamp(log, "inf", 3), "has the timestamp inf;"),
    # (a 1e300 s gap took 24 GB of memory and was killed; a 1 h one 340 MB)
    ("far.log", lambda log: _with_first_stamp(log, "1e300", 5),
     "spans 1e+300 s from its first frame; a log of at most 600 s is allowed"),
    ("garbage.db", lambda log: b"SQLite format 3\x00" + bytes(1000),
     "cannot be read as a bus log (file is not a database)"),
    ("record.mf4", lambda log: b"not mdf",
     "cannot be read as a bus log" if MF4_READY else "reading a .mf4 log needs the optional "
     "package asammdf, which is not installed (pip install asammdf)"),
])
def test_hostile_logs_are_one_line_errors(capsys, hil_folder, tmp_path: Path, name: str,
                                          content, message: str) -> None:
    out, _, _ = hil_folder
    log = tmp_path / name
    data = content(out / "bus.log")
    log.write_bytes(data if isinstance(data, bytes) else data.encode())
    line = _error(capsys, ["replay", str(out / "firmware"), str(log)])
    assert message in line, line
    assert list(tmp_path.iterdir()) == [log]


def test_a_damaged_firmware_folder_is_refused(capsys, hil_folder, tmp_path: Path) -> None:
    """Its report.json name becomes file paths: ``../../x`` would leave the folder."""
    out, _, _ = hil_folder
    damaged = tmp_path / "firmware"
    shutil.copytree(out / "firmware", damaged)
    report = json.loads((damaged / "report.json").read_text())
    (damaged / "report.json").write_text(json.dumps({**report, "name": "../../x"}))
    line = _error(capsys, ["replay", str(damaged), str(out / "bus.log")])
    assert "is not a generated firmware folder (no readable report.json with a name" in line


def test_uml_lane_reruns_the_command_inside_uml(monkeypatch, tmp_path: Path) -> None:
    calls: list[list[str]] = []
    monkeypatch.setattr(hil_run, "run_in_uml_lane", lambda argv: calls.append(argv) or 7)
    monkeypatch.setattr("tflm_codegen.firmware_sim.hil.uml.kernel_has_vcan",
                        lambda interface="vcan0": False)
    out = tmp_path / "hil"
    assert main(["hil", str(EXAMPLE), "--out", str(out), "--steps", "10",
                 "--mode", "realtime"]) == 7          # no --lane and no vcan: uml
    assert calls == [["hil", str(EXAMPLE), "--lane", "vcan", "--mode", "realtime",
                      "--channel", "vcan0", "--out", str(out), "--log", "bus.log",
                      "--as-lane", "uml", "--steps", "10"]]
    assert not out.exists()


@pytest.mark.parametrize(("lane", "set_up"), [(None, False), (None, True), ("uml", False)])
def test_the_uml_lane_says_what_it_does_first(capsys, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch,
                                              lane: str | None, set_up: bool) -> None:
    """One stderr line before UML starts: why, what the first set-up fetches and where,
    how to choose another lane; the inner command gets absolute paths (any folder)."""
    from tflm_codegen.firmware_sim.hil import uml

    calls: list[list[str]] = []
    monkeypatch.setattr(hil_run, "run_in_uml_lane", lambda argv: calls.append(argv) or 7)
    monkeypatch.setattr(uml, "choose_lane", lambda channel: "uml")
    monkeypatch.setenv(uml.CACHE_ENV, str(tmp_path / "cache"))
    if set_up:
        (tmp_path / "cache" / "root").mkdir(parents=True)
        manifest = {"sha256": uml.PACKAGE_SHA256, "files": {"usr/bin/linux.uml": "0" * 64}}
        (tmp_path / "cache" / "root" / ".tflm-uml-complete").write_text(json.dumps(manifest))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cfg.yaml").write_text(EXAMPLE.read_text())
    argv = ["hil", "cfg.yaml", "--steps", "5", *(["--lane", lane] if lane else [])]
    assert main(argv) == 7
    (line,) = capsys.readouterr().err.splitlines()
    why = "this kernel has no vcan0, so " if lane is None else ""
    assert line.startswith(f"hil: {why}the run goes inside User-Mode Linux with kernel "
                           "SocketCAN"), line
    if set_up:
        assert f"(set up in {tmp_path / 'cache'})" in line
    else:
        assert ("first time: the project fetches Debian's user-mode-linux package (apt-get "
                "download;") in line and f"unpacks it into {tmp_path / 'cache'}" in line
    assert line.endswith("; --lane vcan (a native vcan interface) or --lane inproc (no kernel "
                         "CAN) choose another lane")
    (inner,) = calls
    assert inner[:4] == ["hil", str(tmp_path / "cfg.yaml"), "--lane", "vcan"]
    assert inner[inner.index("--out") + 1] == str(tmp_path / "build" / "tflm-hil")


def test_the_guest_runs_this_interpreter_unresolved() -> None:
    """A venv's bin/python (a link) finds the venv's packages; its resolved target does not."""
    command = hil_run.uml_lane_command(["hil", "x.yaml"])
    assert command == [sys.executable, "-P", "-m", "tflm_codegen.cli", "hil", "x.yaml"]

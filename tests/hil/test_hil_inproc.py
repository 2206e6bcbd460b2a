"""HIL on the inproc lane: the generated application in-process on python-can ``virtual``.

The whole section 4 scenario in lockstep (:func:`tflm_codegen.firmware_sim.hil.run.run_hil`): the
firmware's improved observer (ILO, from its estimate frames) tracks the FE truth much better than
the Python float64 conventional observer (CO) on the same measurements, and agrees with the
Python float64 ILO on those measurements within half an output step plus the float32
error; every record is written. Then the harness itself: determinism of the simulated
clock, the send hook and status listeners the fault tests rely on, a power cycle of the
firmware mid-run, and a short real-time run.

Bounds (documented in README, "Hardware-in-the-loop runs"):

* CO rms / ILO rms >= :data:`MIN_RATIO` at every configured point (measured 35-36);
* |firmware ILO - float64 ILO| <= :data:`REFERENCE_BOUND` (half of the 2 µm / 0.2 mm/s
  output resolution step plus the L0->L1 float32 error of the README's ladder table).
"""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import can
import numpy as np
import pytest

from tflm_codegen.can.layout import STATUS_PAGES
from tflm_codegen.config.document import load_config
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.lanes import build_firmware, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode
from tflm_codegen.firmware_sim.hil.run import HilRun, run_hil
from tflm_codegen.sim.scenario import estimate, simulate_truth

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's design and scenario: the bounds below are its (CO vs ILO, 0.3 m offset)."""
MIN_RATIO = 10.0
CANDUMP_LINE = re.compile(r"\(\d+\.\d{6}\) vcan0 [0-9A-F]{3}#[0-9A-F]{0,16}")
"""A classic frame of 11-bit id as can-utils' candump -L prints it."""
REFERENCE_BOUND = {"slider_position": 2e-6, "slider_velocity": 2e-4, "tip_deflection": 1.1e-6,
                   "deflection": 1.1e-6}
"""|firmware − float64 ILO| per signal: m, m/s, m, m."""


@pytest.fixture(scope="module")
def run() -> HilRun:
    return run_hil(EXAMPLE, "inproc", "lockstep")


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    work = tmp_path_factory.mktemp("inproc")
    out = generate(EXAMPLE, work / "tflm")
    return out, build_firmware("inproc", out, work / "build")


def test_ilo_tracks_the_truth_far_better_than_co(run: HilRun) -> None:
    records = run.records
    assert records.valid.all() and run.records.summary["valid_rows"] == 2500
    co, ilo = records.metrics["CO"], records.metrics["ILO"]
    for c, i in zip(co["points"], ilo["points"], strict=True):
        assert c["rms"] / i["rms"] >= MIN_RATIO, (c, i)
        assert i["max"] < c["max"] / MIN_RATIO
    assert co["tip_deflection"]["rms"] / ilo["tip_deflection"]["rms"] >= MIN_RATIO


def test_firmware_matches_the_float64_ilo_on_the_same_measurements(run: HilRun) -> None:
    config = run.config
    reference = estimate(design_observer(config), run.records.truth, config.observer.points,
                         config.scenario.observer_start)
    firmware = run.records.estimates["ILO"]
    for name, bound in REFERENCE_BOUND.items():
        error = np.abs(getattr(firmware, name) - getattr(reference, name))
        assert error.max() <= bound, (name, error.max())


def test_every_sample_answered_and_counted(run: HilRun) -> None:
    counts = run.records.summary["counts"]
    assert counts["sent"] == 2500 and counts["unanswered"] == 0 and counts["invalid"] == 0
    assert counts["rejected"] == 0 and counts["foreign"] == 0
    assert counts["received"] == 2 * 2500 + 250      # two estimate frames, status every 10 ms
    assert run.records.summary["firmware"] == ("stopped: 2500 steps (0 predicted), 0 late, 0 "
                                               "restarts, state 1")
    assert run.records.summary["samples"] == {"total": 2500, "updated": 2500, "restarted": 0,
                                              "predicted_missing": 0, "predicted_late": 0,
                                              "lost": 0}
    # the paper's design beats the CO tenfold but not the static estimate of this noise-free
    # scenario (its error is the shape ratio's alone): an honest verdict, exit status 1
    verdict = run.records.summary["verdict"]
    assert not verdict["passed"] and all(p["ILO"] < p["CO"] / MIN_RATIO for p in
                                         verdict["points"])
    assert all(p["ILO"] > p["static"] for p in verdict["points"])
    assert verdict["reasons"] == [f"w({p['x']:g} m): ILO {100 * p['ILO']:.3g} % is not "
                                  f"better than static {100 * p['static']:.3g} %"
                                  for p in verdict["points"]]


def test_records_are_written(run: HilRun, tmp_path: Path) -> None:
    files = run.files
    assert {"bus.log", "hil.csv", "summary.json", "fig7_vibration.png",
            "fig8_vibration_error.png", "firmware/tflm.dbc"} <= set(files)
    assert all(files[n].startswith(b"\x89PNG") for n in files if n.endswith(".png"))
    rows = list(csv.DictReader(io.StringIO(files["hil.csv"].decode())))
    assert len(rows) == 2500 and rows[1]["k"] == "1" and float(rows[1]["t_s"]) == 0.001
    assert float(rows[2499]["truth_w(0.4)_m"]) == pytest.approx(
        run.records.truth.deflection[2499, 0], rel=1e-8)
    assert {"ILO_w(0.5)_m", "CO_w(0.5)_m", "meas_Z_m", "latency_s"} <= set(rows[0])
    summary = json.loads(files["summary.json"])
    assert summary["lane"] == "inproc" and summary["mode"] == "lockstep"
    log = tmp_path / "bus.log"
    log.write_bytes(files["bus.log"])
    frames = list(can.LogReader(log))
    assert len(frames) == 2500 + 5250
    assert frames[0].timestamp == 0.0 and frames[-1].timestamp == pytest.approx(2.499)
    # candump -L exactly as can-utils writes it (no python-can direction mark), in time order
    assert all(CANDUMP_LINE.fullmatch(line) for line in files["bus.log"].decode().splitlines())
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)


def _lockstep(built: tuple[Path, Path], steps: int, hook=None, listeners=()) -> tuple:
    out, library = built
    config = load_config(EXAMPLE)
    codec = CanCodec.from_folder(out)
    with open_lane("inproc", out, out.parent, firmware_file=library) as (bus, firmware):
        node = PlantNode(config, codec, bus, list(listeners), answer_timeout=0.05)
        if hook is not None:
            node.send = hook(node, firmware)
        log = node.run_lockstep(steps)
    return node, log


def test_simulated_clock_makes_runs_identical(built, tmp_path: Path) -> None:
    logs = []
    for run_no in range(2):
        path = tmp_path / f"run{run_no}.log"
        logger = can.Logger(path)
        _lockstep(built, 300, listeners=[logger])
        logger.stop()
        logs.append(path.read_bytes())
    assert logs[0] == logs[1] and logs[0].count(b"\n") == 300 + 600 + 30


def test_send_hook_drops_and_status_listeners_see_status(built) -> None:
    seen: list[int] = []

    def dropping(node, firmware):
        plain = node.send

        def send(msg: can.Message) -> None:
            if node.loop.k not in (100, 101):       # samples 100 and 101 never go out
                plain(msg)
        node.status_listeners.append(lambda t, frame: seen.append(frame.signals["Page"]))
        return send

    node, log = _lockstep(built, 200, dropping)
    # 99 -> 102 is an alive-counter step of 3 <= can.max_counter_delta = 4: when sample 102
    # comes the firmware answers 100 and 101 by predictions, then 102 by an update; their
    # answers fill rows 101..103 although they came after the node gave up waiting
    assert log.counts["unanswered"] == 0 and np.isfinite(log.estimates).all()
    assert log.steps_kind[99:103].tolist() == [0, 1, 1, 0]       # UPDATE, PREDICT x 2, UPDATE
    assert log.counts["sent"] == 198
    assert len(log.sent) == 200                   # what the node handed to its send hook
    pages = list(range(len(STATUS_PAGES)))
    assert seen[:len(pages) + 1] == [*pages, 0] and len(seen) == len(node.status) == 20
    states = {(frame.signals["State"], frame.signals["Cause"]) for _, frame in node.status}
    assert states == {(1, 0)}             # RUNNING throughout: the gap was bridged


def test_power_cycle_mid_run(built) -> None:
    def cycling(node, firmware):
        plain = node.send

        def send(msg: can.Message) -> None:
            if node.loop.k == 150 and firmware.running:
                assert firmware.kill().returncode < 0
                firmware.start()                      # observer starts over at x̂ = 0
            plain(msg)
        return send

    _, log = _lockstep(built, 300, cycling)
    assert log.counts["unanswered"] == 0 and log.counts["invalid"] == 0
    # after the restart the status frame's alive counter starts again at 0: the plant's E2E
    # check rejects the first one (a jump), then takes it as reference; the estimate frames
    # carry the sample's counter, so the answer to sample 150 is valid
    assert log.counts["rejected"] == 1
    assert np.isfinite(log.estimates).all()
    # the restarted observer started over at x̂ = 0 (the slider is at 0.32 m)
    assert abs(log.estimates[151, 0]) < 0.1 < 0.3 < log.estimates[150, 0]


def test_short_realtime_run_reports_deadlines(built) -> None:
    out, library = built
    config = load_config(EXAMPLE)
    with open_lane("inproc", out, out.parent, mode="periodic", firmware_file=library,
                   sample_time=config.observer.sample_time) as (bus, _):
        log = PlantNode(config, CanCodec.from_folder(out), bus).run_realtime(300)
    assert log.mode == "realtime" and log.elapsed >= 0.299
    assert log.counts["deadline_misses"] == int(np.count_nonzero(log.lateness >= 1e-3))
    assert np.isfinite(log.lateness).all() and (log.lateness >= 0).all()
    assert log.counts["rejected"] == 0 and log.counts["unanswered"] == 0
    assert np.isfinite(log.estimates).all()
    # every sample is answered once; a latency is missing only where the answer came before
    # the sample (it was late: the periodic firmware had predicted it)
    predicted_late = (log.steps_kind == 1) & np.isfinite(log.send_time)
    assert not (np.isnan(log.latency) & ~predicted_late).any()


def test_can_fd_with_a_separate_force_frame(tmp_path: Path) -> None:
    config = tmp_path / "fd.yaml"
    config.write_text(EXAMPLE.read_text() + "can:\n  fd: true\n  frames:\n    force: {id: 0x101}\n"
                      "    status: {id: 0x18FF0300, extended: true}\n")
    run = run_hil(config, "inproc", "lockstep", steps=300)
    counts = run.records.summary["counts"]
    assert counts["sent"] == 600 and counts["unanswered"] == 0 and counts["rejected"] == 0
    assert counts["received"] == 300 + 30            # one FD estimate frame per sample
    co, ilo = run.records.metrics["CO"], run.records.metrics["ILO"]
    for c, i in zip(co["points"], ilo["points"], strict=True):
        assert c["rms"] / i["rms"] >= MIN_RATIO


def test_a_tap_reaches_the_plant_node(tmp_path: Path) -> None:
    """The plant node runs the scenario's ClosedLoop: a tap's tip force acts in the loop
    (the truth is the simulated one, ringing from the blow) and the firmware follows it."""
    config = tmp_path / "tap.yaml"
    config.write_text(EXAMPLE.read_text().replace(
        "scenario:\n", "scenario:\n  move: {kind: tap, impulse: 0.01, time: 0.3}\n", 1)
        .replace("  acceleration:", "  # acceleration:")
        .replace("  acceleration_time:", "  # acceleration_time:"))
    run = run_hil(config, "inproc", "lockstep", steps=600)
    truth = run.records.truth
    expected = simulate_truth(load_config(config))
    assert np.array_equal(truth.tip_deflection, expected.tip_deflection[:600])
    assert np.abs(truth.tip_deflection[truth.time > 0.3]).max() > 1e-3
    assert np.abs(truth.tip_deflection[truth.time <= 0.3]).max() < 1e-6
    assert run.records.summary["counts"]["unanswered"] == 0
    after = truth.time > 0.4
    tip = run.records.estimates["ILO"].tip_deflection[after]
    assert np.corrcoef(tip, truth.tip_deflection[after])[0, 1] > 0.9


SHIPPED = ROOT / "examples" / "paper_table1.yaml"


def test_shipped_design_in_the_loop_beats_both_baselines() -> None:
    """The recommended design over CAN: the firmware's estimates (from its frames) beat the
    static estimate and the conventional observer on the same quantized measurements, and
    the summary shows all four estimators. (Its agreement with the float64 reference is
    the L1 rung's, tests/toolchain/test_ladder.py.)"""
    shipped = run_hil(SHIPPED, "inproc", "lockstep")
    metrics = shipped.records.metrics
    assert sorted(metrics) == ["CO", "CO_measured", "ILO", "static"]
    assert shipped.records.valid.all()
    for i in range(2):
        ilo = metrics["ILO"]["points"][i]["nrms"]
        assert ilo < metrics["static"]["points"][i]["nrms"]
        assert ilo < metrics["CO_measured"]["points"][i]["nrms"]
    summary = json.loads(shipped.files["summary.json"])
    assert sorted(summary["metrics"]) == sorted(metrics)

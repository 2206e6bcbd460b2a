"""HIL tracking over kernel SocketCAN: the real firmware process against the FE plant.

The firmware is the generated SocketCAN port built by its Makefile fragment
(:func:`tflm_codegen.firmware_sim.hil.lanes.build_firmware`), a process of its own on vcan0; the
plant node (:mod:`tflm_codegen.firmware_sim.hil.plant_node`) runs the section 4 scenario through
python-can.

* lockstep, the whole scenario (2,500 samples): the firmware's improved observer (ILO)
  beats the Python float64 conventional observer (CO) on the same measurements by
  CO rms / ILO rms >= :data:`MIN_RATIO` at each configured point and the tip (measured
  32-36), matches the Python float64 ILO within :data:`REFERENCE_BOUND` (half an output
  step plus the float32 error), and every estimate frame on the bus passes the E2E check
  and decodes to finite values;
* real time at 1 kHz for :data:`REALTIME_STEPS` samples, the firmware in periodic mode on
  its own timer: deadline misses, lateness and latency are reported (vcan measurements);
  no frame is rejected, every sample is answered (late ones by a prediction) and the ILO
  still beats the CO by :data:`MIN_RATIO_RT` (its error against the lockstep run's, with
  the bus models of the issue, is benchmarks/realtime.py's, on the shipped example).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import can
import numpy as np
import pytest

from helpers.timing import without_collector_pauses
from tflm_codegen.config.document import load_config
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EReceiver
from tflm_codegen.firmware_sim.hil.lanes import build_firmware, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantLog, PlantNode
from tflm_codegen.firmware_sim.hil.records import HilRecords, build_records
from tflm_codegen.sim.scenario import estimate

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's design and scenario: the bounds below are its (CO vs ILO, 0.3 m offset)."""
MIN_RATIO = 10.0
MIN_RATIO_RT = 5.0
REALTIME_STEPS = 1000
REFERENCE_BOUND = {"slider_position": 2e-6, "slider_velocity": 2e-4, "tip_deflection": 1.1e-6,
                   "deflection": 1.1e-6}
"""|firmware − float64 ILO| per signal (m, m/s, m, m), as tests/hil/test_hil_inproc.py."""

Report = Callable[[str, float, str], None]


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    work = tmp_path_factory.mktemp("hil_tracking")
    out = generate(EXAMPLE, work / "tflm")
    return out, build_firmware("vcan", out, work / "build")


def _run(built: tuple[Path, Path], mode: str, steps: int | None,
         log_path: Path) -> tuple[HilRecords, PlantLog]:
    out, executable = built
    config = load_config(EXAMPLE)
    codec = CanCodec.from_folder(out)
    firmware_mode = "event" if mode == "lockstep" else "periodic"
    with open_lane("vcan", out, out.parent, mode=firmware_mode,
                   firmware_file=executable) as (bus, firmware):
        logger = can.Logger(log_path)
        node = PlantNode(config, codec, bus, [logger])
        with without_collector_pauses():
            log = node.run_lockstep(steps) if mode == "lockstep" else node.run_realtime(steps)
        logger.stop()
        stopped = firmware.stop()
    assert stopped.returncode == 0, stopped.stderr
    info = {"name": "tflm", "lane": "vcan", "mode": mode, "firmware": stopped.stderr}
    records = build_records(config, design_observer(config), codec, log, info,
                            node.loop.plant.natural_frequencies_hz(3))
    return records, log


@pytest.fixture(scope="module")
def lockstep(built, tmp_path_factory) -> tuple[HilRecords, Path]:
    log_path = tmp_path_factory.mktemp("lockstep") / "bus.log"
    records, _ = _run(built, "lockstep", None, log_path)
    return records, log_path


def test_lockstep_ilo_beats_co_at_every_point(lockstep, vcan_report: Report) -> None:
    records, _ = lockstep
    summary = records.summary
    assert summary["counts"]["unanswered"] == 0 and records.valid.all()
    co, ilo = records.metrics["CO"], records.metrics["ILO"]
    for c, i in zip(co["points"], ilo["points"], strict=True):
        assert c["rms"] / i["rms"] >= MIN_RATIO, (c, i)
    assert co["tip_deflection"]["rms"] / ilo["tip_deflection"]["rms"] >= MIN_RATIO
    vcan_report("HIL lockstep (firmware process, whole scenario)", summary["steps_per_s"],
                "steps/s")


def test_lockstep_matches_the_float64_ilo(lockstep) -> None:
    records, _ = lockstep
    config = load_config(EXAMPLE)
    reference = estimate(design_observer(config), records.truth, config.observer.points,
                         config.scenario.observer_start)
    for name, bound in REFERENCE_BOUND.items():
        error = np.abs(getattr(records.estimates["ILO"], name) - getattr(reference, name))
        assert error.max() <= bound, (name, error.max())


def test_every_estimate_frame_is_protected_and_finite(lockstep, built) -> None:
    records, log_path = lockstep
    codec = CanCodec.from_folder(built[0])
    receiver = E2EReceiver(codec)
    estimates = [m for m in can.LogReader(log_path)
                 if m.is_rx and codec.db.get_message_by_frame_id(m.arbitration_id).name
                 .startswith("Estimate")]
    assert len(estimates) == 2 * 2500
    for msg in estimates:
        signals = receiver.receive(msg).signals          # raises on a CRC or counter error
        assert all(np.isfinite(v) for v in signals.values())
    assert records.summary["counts"]["rejected"] == 0


def test_realtime_1khz_reports_deadlines(built, tmp_path: Path, vcan_report: Report) -> None:
    records, log = _run(built, "realtime", REALTIME_STEPS, tmp_path / "rt.log")
    summary, counts = records.summary, records.summary["counts"]
    assert summary["steps"] == REALTIME_STEPS and summary["elapsed_s"] >= 0.999
    assert counts["rejected"] == 0 and counts["invalid"] == 0 and counts["foreign"] == 0
    assert counts["deadline_misses"] == int(np.count_nonzero(log.lateness >= 1e-3))
    assert counts["unanswered"] == 0 and counts["answered_twice"] == 0
    late, latency = summary["lateness"], summary["latency"]
    vcan_report("HIL realtime 1 kHz: deadline misses", counts["deadline_misses"],
                f"of {REALTIME_STEPS}")
    vcan_report("HIL realtime 1 kHz: lateness p99", late["p99_us"], "us")
    vcan_report("HIL realtime 1 kHz: latency p50", latency["p50_us"], "us")
    vcan_report("HIL realtime 1 kHz: latency max", latency["max_us"], "us")
    co, ilo = records.metrics["CO"], records.metrics["ILO"]
    for c, i in zip(co["points"], ilo["points"], strict=True):
        assert c["rms"] / i["rms"] >= MIN_RATIO_RT, (c, i, summary["samples"], late)


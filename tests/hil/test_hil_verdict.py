"""What a HIL run scores and what it concludes (inproc lane, the shipped example).

* The window: one definition (:func:`tflm_codegen.sim.scenario.scored_rows`) for check,
  report and hil. A 1,000-sample run scores its 500 rows from ``scenario.metrics_start`` =
  0.5 s on, and the summary's error equals the one computed here from ``hil.csv`` alone.
* Content, not arrival: over a bus that drifts, jitters, loses, duplicates and reorders
  frames, every sample is answered once, every row is the answer to its sample (the
  firmware's realtime estimates equal its own lockstep estimates row by row where both
  updated with the same measurements) and the error stays within 1.2x the lockstep run's.
  Being real time, this needs a host that keeps the schedule to a few ms: on the two
  cores loaded by three busy loops besides, one run in three restarted once (2 samples
  lost, the plant's sends up to 8 ms late), as the firmware must after such a silence.
* The verdict and the exit status: a clean realtime run prints "beats static and CO" and
  exits 0; the same run of a firmware sabotaged to reuse the previous measurement for a
  missing sample (what a scheduler that steps with "the latest valid sample" does) exits
  1, and with ``--exit-zero`` 0, the FAILED lines printed either way.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.cli import main
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.bus_model import BusModel
from tflm_codegen.firmware_sim.hil.run import HilRun, run_hil

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
HARSH = BusModel(drift_ppm=1500.0, jitter_us=300.0, loss=0.02, duplicates=0.01, reorder=0.01,
                 seed=5)
"""Harsher than the benchmark's bus: a drift of 1500 ppm slips a sample every ~670."""


@pytest.fixture(scope="module")
def lockstep() -> HilRun:
    return run_hil(EXAMPLE, "inproc", "lockstep")


def _csv(run: HilRun) -> dict[str, np.ndarray]:
    rows = list(csv.DictReader(io.StringIO(run.files["hil.csv"].decode())))
    return {key: np.array([float(r[key]) if r[key] else np.nan for r in rows])
            for key in rows[0]}


def test_a_1000_sample_run_scores_its_500_rows_from_metrics_start() -> None:
    run = run_hil(EXAMPLE, "inproc", "lockstep", steps=1000)
    summary = json.loads(run.files["summary.json"])
    assert summary["scored_rows"] == 500 and summary["scored_from_s"] == 0.5
    table = _csv(run)
    rows = table["t_s"] >= 0.5 - 1e-9
    assert np.count_nonzero(rows) == 500
    for i, x in enumerate(run.config.observer.points):
        truth, ilo = table[f"truth_w({x:g})_m"][rows], table[f"ILO_w({x:g})_m"][rows]
        nrms = np.sqrt(np.mean((truth - ilo) ** 2)) / np.sqrt(np.mean(truth**2))
        point = summary["metrics"]["ILO"]["points"][i]
        assert point["nrms"] == pytest.approx(nrms, rel=1e-6)
        assert point["rms"] < point["max"]            # not one row: rms == max


def _host_stalled(realtime: HilRun) -> bool:
    """Whether the plant node's sends were held up longer than the firmware bridges
    (``can.max_counter_delta`` samples): a silence of the host, which no bus model makes,
    after which the firmware must restart and samples are lost (module doc)."""
    bridged = realtime.config.can.max_counter_delta * realtime.config.observer.sample_time
    return realtime.records.summary["lateness"]["max_us"] >= 1e6 * bridged


def _check_realtime_run(realtime: HilRun, lockstep: HilRun) -> int:
    """Assert what every realtime run over :data:`HARSH` must hold; return how many rows
    before its first prediction were compared with the lockstep run (and were equal), or
    -1 for a run that lost samples to a host stall (:func:`_host_stalled`): it is repeated."""
    samples = realtime.records.summary["samples"]
    counts = realtime.records.summary["counts"]
    assert counts["answered_twice"] == 0
    if samples["lost"] and _host_stalled(realtime):
        return -1
    assert samples["lost"] == 0, (samples, realtime.records.summary["lateness"])
    assert counts["bus_lost"] >= 30 and counts["bus_duplicated"] >= 10
    assert counts["bus_reordered"] >= 10
    assert samples["predicted_missing"] >= counts["bus_lost"] - 2   # a lost force frame too
    # where both runs updated with the sample's own measurements from the same state
    # history, the realtime row is the lockstep row: every row sits with its sample
    table, reference = _csv(realtime), _csv(lockstep)
    same = (table["ILO_step"] == 0) & (reference["ILO_step"] == 0)
    first_prediction = int(np.argmax(table["ILO_step"] == 1))
    same[first_prediction:] = False
    for x in realtime.config.observer.points:
        column = f"ILO_w({x:g})_m"
        assert np.array_equal(table[column][same], reference[column][same])
    for i in range(len(realtime.config.observer.points)):
        rt = realtime.records.metrics["ILO"]["points"][i]["nrms"]
        ls = lockstep.records.metrics["ILO"]["points"][i]["nrms"]
        assert rt <= 1.2 * ls, (rt, ls)
    assert realtime.records.summary["verdict"]["passed"]
    return int(np.count_nonzero(same))


def test_realtime_rows_are_the_answers_to_their_samples(lockstep: HilRun) -> None:
    """The row comparison needs a run whose first prediction comes 20 samples in or later.
    Which samples come after the firmware's deadline depends on the phase of its timer
    against the plant's sends, which each run sets anew when it starts: with the bus's
    ±300 µs jitter about 25 of 2,000 are late in a quiet run, and one of them can be the
    15th (seen in CI), where the state history parts from the lockstep run's. Every run
    must hold everything else; for the comparison the run is repeated, at most five times
    in all, until one has 20 rows before its first prediction; a run that lost samples to a
    host stall (its plant node's sends held up past what the firmware bridges, which no bus
    model makes; seen in CI on a slow machine) is repeated too, and lost samples without
    such a stall fail."""
    compared = [_check_realtime_run(run_hil(EXAMPLE, "inproc", "realtime", bus_model=HARSH),
                                    lockstep)]
    while compared[-1] < 20 and len(compared) < 5:
        compared.append(_check_realtime_run(
            run_hil(EXAMPLE, "inproc", "realtime", bus_model=HARSH), lockstep))
    assert compared[-1] >= 20, compared


def _sabotaged(folder: Path) -> Path:
    """A copy of the generated folder whose application, for a missing sample, steps with
    the previous measurement again instead of predicting."""
    app = folder / "tflm_app.c"
    text = app.read_text()
    patched = text.replace(
        "static void tflm_app_predict(tflm_app_t *app)\n{\n"
        "    tflm_predict(&app->observer, app->force);",
        "static float sabotage_z = 0.0f;\nstatic float sabotage_w = 0.0f;\n\n"
        "static void tflm_app_predict(tflm_app_t *app)\n{\n"
        "    tflm_step(&app->observer, app->force, sabotage_z, sabotage_w);")
    patched = patched.replace(
        "    tflm_step(&app->observer, app->force, s->slider_pos, s->tip_deflection);\n",
        "    tflm_step(&app->observer, app->force, s->slider_pos, s->tip_deflection);\n"
        "    sabotage_z = s->slider_pos;\n    sabotage_w = s->tip_deflection;\n")
    assert patched.count("sabotage_z") == 3, "the application's text changed: update the patch"
    app.write_text(patched)
    return folder


def _hil(args: list[str]) -> tuple[int, list[str]]:
    capture = io.StringIO()
    with contextlib.redirect_stdout(capture):
        status = main(["hil", str(EXAMPLE), "--lane", "inproc", "--mode", "realtime",
                       "--scheduling", "event", "--loss", "0.05", *args])
    return status, capture.getvalue().splitlines()


def test_the_exit_status_follows_the_verdict(tmp_path: Path) -> None:
    status, lines = _hil(["--out", str(tmp_path / "clean")])
    assert status == 0
    assert lines[-2] == "verdict:   beats static and CO at every point, no sample lost"
    firmware = generate(EXAMPLE, tmp_path / "fw")
    shutil.copytree(firmware, tmp_path / "sabotaged")
    sabotaged = _sabotaged(tmp_path / "sabotaged")
    status, lines = _hil(["--out", str(tmp_path / "bad"), "--firmware", str(sabotaged)])
    failed = [line for line in lines if line.startswith("verdict:   FAILED")]
    assert status == 1 and failed, "\n".join(lines)
    assert all("is not better than static" in line for line in failed)
    status, again = _hil(["--out", str(tmp_path / "explore"), "--firmware", str(sabotaged),
                          "--exit-zero"])
    assert status == 0 and [line for line in again if "FAILED" in line] == failed

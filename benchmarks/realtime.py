"""Realtime HIL over a real bus's faults: the firmware on its own timer keeps its accuracy.

For each lane, on the shipped example's whole scenario (2,000 samples; the firmware
generated and built as ``tflm-codegen hil`` does, :func:`tflm_codegen.firmware_sim.hil.run.
run_hil`):

* **baseline**: one lockstep run (firmware in event mode, every sample answered in turn),
  measured in the same run;
* **realtime**: ``--runs`` runs paced at the sample time over the bus model of issue 18
  (:class:`tflm_codegen.firmware_sim.hil.bus_model.BusModel`): the sensor node's clock
  drifting by +100 ppm and -100 ppm in turn against the firmware's, ±300 µs of send
  jitter, 1 % of the frames lost and 0.5 % duplicated, each run with its own seed; the
  firmware in ``--scheduling`` (default ``periodic``: its own 1 ms timer).

Every estimate is scored against the truth of the sample it answers, over the one window
of every score (from ``scenario.metrics_start`` on). Printed per run and point: the
firmware's normalized error over the lockstep run's (target ≤ 1.2) and over the static
estimate's on the same rows (target ≤ 0.7), and what became of the samples (updated,
predicted because missing on the bus or late, restarted, lost). Exit status 1 when a run
misses a target.

Lanes: ``inproc`` (the application as a library in this process) and ``uml`` (the vcan lane
inside User-Mode Linux: this script re-runs itself there with ``--inside``; natively
``vcan`` when the kernel has vcan0).

``--load N`` runs N busy processes beside every run (lockstep and realtime, both lanes; on
the 2 cores here, 2 take the whole machine): a host that holds up the plant node and the
firmware's task for milliseconds at a time, as a loaded PC or CI machine does.

Run: python3 benchmarks/realtime.py [--runs 5] [--lanes inproc,uml] [--scheduling periodic]
     [--load 0]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import sys
from collections.abc import Iterator
from pathlib import Path

from inside_uml import measure_inside_uml

from tflm_codegen.firmware_sim.hil import uml
from tflm_codegen.firmware_sim.hil.bus_model import BusModel
from tflm_codegen.firmware_sim.hil.run import run_hil

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
CHANNEL = "vcan0"
LOCKSTEP_RATIO = 1.2
STATIC_RATIO = 0.7


def bus(run: int) -> BusModel:
    """The bus of realtime run ``run``: drift alternating +100 / -100 ppm, its own seed."""
    return BusModel(drift_ppm=100.0 if run % 2 == 0 else -100.0, jitter_us=300.0, loss=0.01,
                    duplicates=0.005, seed=1000 + run)


def _spin() -> None:
    while True:
        pass


@contextlib.contextmanager
def host_load(processes: int) -> Iterator[None]:
    """``processes`` busy loops on this machine for the duration of the block."""
    spinners = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(processes)]
    for spinner in spinners:
        spinner.start()
    try:
        yield
    finally:
        for spinner in spinners:
            spinner.terminate()
            spinner.join()


def _point_errors(summary: dict) -> list[dict[str, float]]:
    metrics = summary["metrics"]
    return [{"x": p["x"], "ILO": p["nrms"], "static": s["nrms"]}
            for p, s in zip(metrics["ILO"]["points"], metrics["static"]["points"],
                            strict=True)]


def measure_lane(lane: str, runs: int, scheduling: str) -> dict[str, object]:
    """The lockstep baseline and ``runs`` realtime runs on ``lane`` (``vcan`` or ``inproc``)."""
    lockstep = run_hil(EXAMPLE, lane, "lockstep").records.summary
    realtime = []
    for run in range(runs):
        model = bus(run)
        summary = run_hil(EXAMPLE, lane, "realtime", scheduling=scheduling,
                          bus_model=model).records.summary
        realtime.append({"bus": model.describe(), "points": _point_errors(summary),
                         "samples": summary["samples"], "counts": summary["counts"],
                         "verdict": summary["verdict"]["passed"]})
    return {"lockstep": _point_errors(lockstep), "realtime": realtime}


def report(results: dict[str, dict]) -> bool:
    """Print the ratios of every run; True when every one meets its target."""
    ok_all = True
    for lane, result in results.items():
        baseline = {p["x"]: p["ILO"] for p in result["lockstep"]}
        print(f"{lane} lane; lockstep ILO: " + ", ".join(
            f"w({x:g} m) {100 * e:.3g} %" for x, e in baseline.items()))
        print(f"  {'run':<4} {'point':<9} {'ILO %':>7} {'/lockstep':>10} {'/static':>8}  "
              "samples: updated, predicted missing/late, restarted, lost; deadline misses")
        for number, run in enumerate(result["realtime"]):
            s, c = run["samples"], run["counts"]
            for i, point in enumerate(run["points"]):
                to_lockstep = point["ILO"] / baseline[point["x"]]
                to_static = point["ILO"] / point["static"]
                ok = to_lockstep <= LOCKSTEP_RATIO and to_static <= STATIC_RATIO
                ok_all &= ok
                tail = (f"  {s['updated']}, {s['predicted_missing']}/{s['predicted_late']}, "
                        f"{s['restarted']}, {s['lost']}; {c['deadline_misses']}"
                        if i == 0 else "")
                print(f"  {number:<4} w({point['x']:g} m) {100 * point['ILO']:>7.3g} "
                      f"{to_lockstep:>10.3f} {to_static:>8.3f}  "
                      f"{'PASS' if ok else 'FAIL'}{tail}")
            print(f"       bus: {run['bus']}")
    print(f"\ntargets: ILO error / lockstep's <= {LOCKSTEP_RATIO}, / static's <= "
          f"{STATIC_RATIO}, at every point of every run: {'PASS' if ok_all else 'FAIL'}")
    return ok_all


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--lanes", default="inproc,uml")
    parser.add_argument("--scheduling", default="periodic", choices=("periodic", "event"))
    parser.add_argument("--load", type=int, default=0,
                        help="busy processes beside every run (default 0)")
    parser.add_argument("--inside", action="store_true",
                        help="measure the vcan lane here and print JSON (used inside UML)")
    args = parser.parse_args()
    if args.inside:
        print(json.dumps(measure_lane("vcan", args.runs, args.scheduling)))
        return 0
    results: dict[str, dict] = {}
    lanes = args.lanes.split(",")
    with host_load(args.load):
        if "inproc" in lanes:
            results["inproc"] = measure_lane("inproc", args.runs, args.scheduling)
        if "uml" in lanes and uml.kernel_has_vcan(CHANNEL):
            results["vcan"] = measure_lane("vcan", args.runs, args.scheduling)
        elif "uml" in lanes:
            inner = measure_inside_uml(__file__, ["--runs", str(args.runs), "--scheduling",
                                                  args.scheduling], cwd=ROOT, timeout=1800)
            if inner is None:
                return 2
            results["uml"] = inner
    print(f"shipped example ({EXAMPLE.name}), {args.runs} realtime runs per lane, "
          f"{args.scheduling} scheduling, {args.load} busy process(es) beside\n")
    return 0 if report(results) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Robust tuning of the shipped example: wall time on 1 and 2 local Dask workers.

Runs ``tflm-codegen tune`` exactly as a user does (a new process: start-up, the scenario
set's truth runs, the MPGA, the plot and the file written) with ``--workers 1``
(everything in one process, no Dask) and ``--workers 2`` (a local Dask cluster of two
single-threaded worker processes), interleaved :data:`REPEATS` times, on two configs:

* ``examples/paper_table1.yaml`` as shipped (its scenario set: 48 scenarios);
* the same with the set widened by the motions of issue 20 (:data:`WIDENED_MOVES`: a
  reversing jerk-limited S-curve, scans of 0.1 and 1 mm, a tap; 112 scenarios) and
  ``error_limit: 100`` (at 0.1 mm every estimator passes 100 %), as
  ``benchmarks/stick_slip_designs.py`` tuned its slow gain;

and prints the medians, the speed-up of 2 workers over 1 and the widened set's time over
the shipped set's. The fitness is the same on 1 and 2 workers (the same seed gives the same
result: checked).

Targets (issues 9 and 20): at least 24 scenarios; the 2-worker run (the default on a
2-core machine) within 30 s, on both sets. Exit status 1 when one is missed.

Run: ``python3 benchmarks/robust_tuning.py`` (~5 min).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tflm_codegen.config.document import load_config

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
REPEATS = 3
MIN_SCENARIOS = 24
MAX_SECONDS = 30.0
LAST_MOVE = "      - {distance: 0.5, velocity: 1.0, acceleration: 100.0}\n"
WIDENED_MOVES = ("      - {distance: 0.2, velocity: 0.6, acceleration: 20, jerk: 1000, legs: 3}\n"
                 "      - {kind: scan, amplitude: 1.0e-4, start_frequency: 1, end_frequency: 30}\n"
                 "      - {kind: scan, amplitude: 1.0e-3, start_frequency: 1, end_frequency: 30}\n"
                 "      - {kind: tap, impulse: 0.005, time: 0.8}\n")
"""The motions the widened set adds after the example's last move (YAML lines)."""


def widened(folder: Path) -> Path:
    """The shipped example with its scenario set widened (module doc), written to
    ``folder``."""
    text = EXAMPLE.read_text()
    if text.count(LAST_MOVE) != 1 or text.count("  error_limit: 0.07") != 1:
        raise AssertionError("the example's tuning section changed: update the benchmark")
    path = folder / "widened.yaml"
    path.write_text(text.replace(LAST_MOVE, LAST_MOVE + WIDENED_MOVES)
                    .replace("  error_limit: 0.07", "  error_limit: 100"))
    return path


def _tune(config: Path, workers: int, out: Path) -> tuple[float, str]:
    """Wall time of one ``tune`` run and the gains file it wrote."""
    command = [sys.executable, "-m", "tflm_codegen.cli", "tune", str(config), "-o", str(out),
               "--workers", str(workers)]
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    return time.perf_counter() - start, out.read_text()


def main() -> int:
    checks: list[tuple[bool, str]] = []
    medians: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, config in (("shipped", EXAMPLE), ("widened", widened(Path(tmp)))):
            scenarios = load_config(config).tuning.scenarios.size
            times: dict[int, list[float]] = {1: [], 2: []}
            results: set[str] = set()
            for repeat in range(REPEATS):
                for workers in (1, 2):
                    seconds, text = _tune(config, workers,
                                          Path(tmp) / f"{name}_w{workers}_{repeat}.yaml")
                    times[workers].append(seconds)
                    results.add("\n".join(line for line in text.splitlines()
                                          if not line.startswith("#")))
            one, two = statistics.median(times[1]), statistics.median(times[2])
            medians[name] = two
            print(f"tflm-codegen tune, {name} set ({config.name}): {scenarios} scenarios, "
                  f"medians of {REPEATS} interleaved runs")
            print("| workers | wall s (median) | runs (s) |\n|---:|---:|---|")
            for workers in (1, 2):
                print(f"| {workers} | {statistics.median(times[workers]):.1f} | "
                      f"{', '.join(f'{t:.1f}' for t in times[workers])} |")
            print(f"speed-up of 2 workers over 1: {one / two:.2f}x")
            checks += [(scenarios >= MIN_SCENARIOS, f"{name}: {scenarios} >= {MIN_SCENARIOS} "
                        "scenarios"),
                       (two <= MAX_SECONDS, f"{name}, 2 workers: {two:.1f} s <= "
                        f"{MAX_SECONDS:g} s"),
                       (len(results) == 1, f"{name}: every run wrote the same tuned gains")]
    print(f"widened set over the shipped set (2 workers): "
          f"{medians['widened'] / medians['shipped']:.2f}x")
    for ok, text in checks:
        print(f"{'PASS' if ok else 'FAIL'}: {text}")
    return 0 if all(ok for ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Robust tuning of the shipped example: wall time on 1 and 2 local Dask workers.

Runs ``tflm-codegen tune examples/paper_table1.yaml`` exactly as a user does (a new
process: start-up, the scenario set's truth runs, the MPGA, the plot and the file
written) with ``--workers 1`` (everything in one process, no Dask) and ``--workers 2``
(a local Dask cluster of two single-threaded worker processes), interleaved
:data:`REPEATS` times, and prints the medians and the speed-up of 2 workers over 1. The
fitness is the same in both (the same seed gives the same result: checked).

Targets (issue 9): at least 24 scenarios; the 2-worker run (the default on a 2-core
machine) within 30 s. Exit status 1 when one is missed.

Run: ``python3 benchmarks/robust_tuning.py`` (~3 min).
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


def _tune(workers: int, out: Path) -> tuple[float, str]:
    """Wall time of one ``tune`` run and the gains file it wrote."""
    command = [sys.executable, "-m", "tflm_codegen.cli", "tune", str(EXAMPLE), "-o", str(out),
               "--workers", str(workers)]
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    return time.perf_counter() - start, out.read_text()


def main() -> int:
    scenarios = load_config(EXAMPLE).tuning.scenarios.size
    times: dict[int, list[float]] = {1: [], 2: []}
    results: dict[int, set[str]] = {1: set(), 2: set()}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(REPEATS):
            for workers in (1, 2):
                seconds, text = _tune(workers, Path(tmp) / f"w{workers}_{repeat}.tuned.yaml")
                times[workers].append(seconds)
                results[workers].add("\n".join(line for line in text.splitlines()
                                               if not line.startswith("#")))
    one, two = statistics.median(times[1]), statistics.median(times[2])
    print(f"tflm-codegen tune {EXAMPLE.name}: {scenarios} scenarios, medians of {REPEATS} "
          "interleaved runs")
    print("| workers | wall s (median) | runs (s) |\n|---:|---:|---|")
    for workers in (1, 2):
        print(f"| {workers} | {statistics.median(times[workers]):.1f} | "
              f"{', '.join(f'{t:.1f}' for t in times[workers])} |")
    print(f"speed-up of 2 workers over 1: {one / two:.2f}x")
    same = len(results[1] | results[2]) == 1
    checks = [(scenarios >= MIN_SCENARIOS, f"{scenarios} >= {MIN_SCENARIOS} scenarios"),
              (two <= MAX_SECONDS, f"2 workers: {two:.1f} s <= {MAX_SECONDS:g} s"),
              (same, "every run wrote the same tuned gains")]
    for ok, text in checks:
        print(f"{'PASS' if ok else 'FAIL'}: {text}")
    return 0 if all(ok for ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())

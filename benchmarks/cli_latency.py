"""Wall time of `tflm-codegen check --json` and `tflm-codegen CONFIG` on the shipped example.

Baseline, measured in the same run and interleaved with the commands: a bare interpreter
start that imports the numeric stack every command needs (numpy, scipy.linalg). Prints
medians over the repeats, the ratio to the baseline, and PASS/FAIL against the 3 s targets
(exit status 1 on a miss).

Run: python3 benchmarks/cli_latency.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
TARGET_S = 3.0


def _seconds(command: list[str], cwd: Path) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, cwd=cwd)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    python = [sys.executable]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        commands = {
            "baseline (import numpy, scipy.linalg)":
                [*python, "-c", "import numpy, scipy.linalg"],
            "tflm-codegen check --json": [*python, "-m", "tflm_codegen.cli", "check", str(EXAMPLE),
                                          "--json"],
            "tflm-codegen CONFIG -o OUT": [*python, "-m", "tflm_codegen.cli", str(EXAMPLE), "-o",
                                           str(work / "out")],
        }
        samples: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.repeats):
            for name, command in commands.items():
                samples[name].append(_seconds(command, work))
    medians = {name: statistics.median(values) for name, values in samples.items()}
    baseline = next(iter(medians.values()))
    failed = False
    print(f"{'command':<40} {'median s':>9} {'x baseline':>11}  target")
    for name, median in medians.items():
        verdict = ""
        if name.startswith("tflm-codegen"):
            ok = median < TARGET_S
            failed |= not ok
            verdict = f"< {TARGET_S:g} s {'PASS' if ok else 'FAIL'}"
        print(f"{name:<40} {median:>9.3f} {median / baseline:>11.2f}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Wall time of the CLI's start, of refusing a bad config, and of the shipped example's runs.

Measured interleaved, in the same run: two baselines, a bare interpreter (``python -c
pass``) and one that imports the numeric stack every design needs (numpy, scipy.linalg);
``tflm-codegen --version`` and ``--help`` (target 0.25 s each: the subcommands import
their machinery when they run, not to register); each subcommand refusing a config that
does not parse (target 0.4 s: refused before SciPy, CasADi and the rest are imported);
``check --json`` and ``CONFIG -o OUT`` on the shipped example (target 3 s). Prints the
median over the repeats, the ratio to ``python -c pass`` and PASS/FAIL (exit status 1 on
a miss).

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
START_S = 0.25
REFUSAL_S = 0.4
RUN_S = 3.0


def _seconds(command: list[str], cwd: Path) -> float:
    """Wall time of ``command``; a refusal (exit status 2) is what some are timed for."""
    start = time.perf_counter()
    status = subprocess.run(command, capture_output=True, cwd=cwd, check=False).returncode
    if status not in (0, 2):
        raise RuntimeError(f"{' '.join(command)} exited with {status}")
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    python = [sys.executable]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "bad.yaml").write_text("plant: [\n")
        cli = [*python, "-m", "tflm_codegen.cli"]
        commands: dict[str, tuple[list[str], float | None]] = {
            "python -c pass": ([*python, "-c", "pass"], None),
            "python -c 'import numpy, scipy.linalg'": (
                [*python, "-c", "import numpy, scipy.linalg"], None),
            "tflm-codegen --version": ([*cli, "--version"], START_S),
            "tflm-codegen --help": ([*cli, "--help"], START_S),
            **{f"tflm-codegen {name} BAD.yaml": ([*cli, name, "bad.yaml"], REFUSAL_S)
               for name in ("generate", "check", "tune", "report", "hil", "identify")},
            "tflm-codegen check --json": ([*cli, "check", str(EXAMPLE), "--json"], RUN_S),
            "tflm-codegen CONFIG -o OUT": ([*cli, str(EXAMPLE), "-o", str(work / "out")], RUN_S),
        }
        samples: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.repeats):
            for name, (command, _) in commands.items():
                samples[name].append(_seconds(command, work))
    medians = {name: statistics.median(values) for name, values in samples.items()}
    baseline = medians["python -c pass"]
    failed = False
    print(f"{'command':<42} {'median s':>9} {'x python -c pass':>17}  target")
    for name, median in medians.items():
        target = commands[name][1]
        verdict = ""
        if target is not None:
            ok = median <= target
            failed |= not ok
            verdict = f"<= {target:g} s {'PASS' if ok else 'FAIL'}"
        print(f"{name:<42} {median:>9.3f} {median / baseline:>17.2f}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

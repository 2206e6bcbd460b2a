"""Accuracy of the shipped example's generated C over its envelope, against the baselines.

The firmware folder of ``examples/paper_table1.yaml`` is generated and its host observer
replay built (the C API, float32, started at the first measured slider position). It
runs on FE truth trajectories of cases drawn inside the example's envelope but not in
its tuning set: payload 0.1–0.4 kg, Young's modulus ±10 %, tip-sensor noise 0–1e-4 m,
trapezoid moves of 0.3–0.6 m (either way) at 0.5–1 m/s and 2–100 m/s², Coulomb guide friction
0–0.6 N on half the cases, structural damping 0.005–0.05 N s/m², a 30-element truth
mesh (the tuning used 10) and new noise seeds; plus the cases of the issue's table
(nominal, noise 5e-5 / 1e-4 m, payload 0.12 kg, moves at 60 and 100 m/s²).

Each estimator's score is the normalized RMS error RMS(ŵ − w)/RMS(w) at 0.4 and 0.5 m
after t = 0.5 s (:mod:`tflm_codegen.firmware_sim.toolchain.accuracy`). It prints one row per
case, the geometric-mean ratios against the static estimate and the conventional
observer measured in the same run, PASS/FAIL against the targets of the issue, and exits
with status 1 when one is missed.

A second table (reported, not scored) shows where a normalized error stops being a
property of the estimator: gentle moves (0.5–1 m/s², 0.05–0.3 m) with the tip sensor at
its 1e-4 m limit, where the vibration is a few sensor σ. Its last column is the tip's
RMS vibration over σ_w; the static estimate's error there is about σ_w / RMS(w(L)) and
the ILO's a fixed share of it.

Run: ``python3 benchmarks/accuracy.py [--cases N] [--workers W]`` (~1 min for 40 cases).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import MoveConfig
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import programs
from tflm_codegen.firmware_sim.toolchain.accuracy import score_case, summarize
from tflm_codegen.sim.executor import open_executor
from tflm_codegen.sim.scenario_set import ScenarioCase, simulate_cases

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
TARGETS = {"gmean_ilo_static": 0.6, "worst_ilo_static": 1.1, "gmean_ilo_co": 0.5,
           "max_ilo": 0.10}
"""Upper limits (issue 9): geometric mean and worst ILO/static, geometric mean ILO/CO, and
the largest ILO error (normalized RMS)."""
SEED = 20261216
TRUTH_ELEMENTS = 30


def issue_cases(config) -> list[tuple[str, ScenarioCase]]:
    """The cases of the issue's table (nominal arm unless stated)."""
    plant = replace(config.plant, fe_elements=TRUTH_ELEMENTS)
    slow = MoveConfig(0.5, 0.5, 2.0)
    fast60, fast100 = MoveConfig(0.5, 1.0, 60.0), MoveConfig(0.5, 1.0, 100.0)
    return [
        ("nominal", ScenarioCase(plant, slow, 0.0, SEED)),
        ("tip noise 5e-5 m", ScenarioCase(plant, slow, 5e-5, SEED + 1)),
        ("tip noise 1e-4 m", ScenarioCase(plant, slow, 1e-4, SEED + 2)),
        ("payload 0.12 kg", ScenarioCase(replace(plant, payload_mass=0.12), slow, 0.0, SEED)),
        ("fast a = 60", ScenarioCase(plant, fast60, 0.0, SEED)),
        ("fast a = 100", ScenarioCase(plant, fast100, 0.0, SEED)),
    ]


def drawn_cases(config, count: int) -> list[tuple[str, ScenarioCase]]:
    """``count`` cases drawn uniformly (log-uniform acceleration) inside the envelope."""
    rng = np.random.default_rng(SEED)
    nominal = config.plant
    cases = []
    for i in range(count):
        plant = replace(nominal, payload_mass=rng.uniform(0.1, 0.4),
                        youngs_modulus=nominal.youngs_modulus * rng.uniform(0.9, 1.1),
                        structural_damping=rng.uniform(0.005, 0.05),
                        coulomb_friction=rng.uniform(0.0, 0.6) if i % 2 else 0.0,
                        fe_elements=TRUTH_ELEMENTS)
        move = MoveConfig(distance=rng.uniform(0.3, 0.6) * rng.choice([-1.0, 1.0]),
                          velocity=rng.uniform(0.5, 1.0),
                          acceleration=float(np.exp(rng.uniform(np.log(2.0), np.log(100.0)))))
        noise = float(rng.choice([0.0, rng.uniform(0.0, 1e-4), 1e-4]))
        case = ScenarioCase(plant, move, noise, SEED + 100 + i)
        cases.append((case.label(nominal), case))
    return cases


def gentle_cases(config) -> list[tuple[str, ScenarioCase]]:
    """Low-excitation moves at the tip sensor's noise limit, each payload of the envelope."""
    cases = []
    for i, move in enumerate((MoveConfig(0.05, 0.1, 0.5), MoveConfig(0.3, 0.5, 0.5),
                              MoveConfig(0.1, 0.2, 1.0), MoveConfig(0.2, 0.3, 1.0))):
        for payload in (0.1, 0.2, 0.4):
            plant = replace(config.plant, payload_mass=payload, fe_elements=TRUTH_ELEMENTS)
            case = ScenarioCase(plant, move, 1e-4, SEED + 500 + i)
            cases.append((case.label(config.plant), case))
    return cases


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=34, help="drawn cases (default 34)")
    parser.add_argument("--workers", type=int, default=None,
                        help="Dask workers for the truth runs (default one per CPU)")
    args = parser.parse_args(argv)
    config = load_config(EXAMPLE)
    design = design_observer(config)
    cases = issue_cases(config) + drawn_cases(config, args.cases)
    gentle = gentle_cases(config)
    executor = open_executor(None, args.workers)
    try:
        truths = simulate_cases(config, [case for _, case in cases + gentle], executor)
    finally:
        executor.close()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        out = work / "out"
        generate(EXAMPLE, out)
        executable = programs.build_host(programs.OBSERVER_REPLAY, out, work / "host")
        every = [score_case(config, design, executable, work, truth, 0.5) for truth in truths]
    scores, gentle_scores = every[:len(cases)], every[len(cases):]
    print(f"accuracy of {EXAMPLE.name}'s generated C (host build), normalized RMS error at "
          f"{', '.join(f'{x:g}' for x in config.observer.points)} m after t = 0.5 s")
    print("| case | ILO % | CO % | static % | ILO / static |\n|---|---:|---:|---:|---:|")
    for (label, _), s in zip(cases, scores, strict=True):
        print(f"| {label} | {_pair(s.ilo)} | {_pair(s.co)} | {_pair(s.static)} | "
              f"{' / '.join(f'{r:.2f}' for r in s.ilo / s.static)} |")
    summary = summarize(scores)
    print(f"\n{len(cases)} cases x {len(config.observer.points)} points: geometric mean "
          f"ILO/static {summary['gmean_ilo_static']:.3f}, worst {summary['worst_ilo_static']:.3f}; "
          f"geometric mean ILO/CO {summary['gmean_ilo_co']:.3f}; largest ILO error "
          f"{100 * summary['max_ilo']:.2f} % (static: {100 * summary['max_static']:.2f} %)")
    print("\nlow excitation at the tip sensor's noise limit (not scored: outside the spread)")
    print("| case | ILO % | CO % | static % | ILO / static | RMS w(L) / sigma_w |\n"
          "|---|---:|---:|---:|---:|---:|")
    first = round(0.5 / config.observer.sample_time)
    for (label, case), s, truth in zip(gentle, gentle_scores, truths[len(cases):],
                                       strict=True):
        snr = np.sqrt(np.mean(truth.tip_deflection[first:] ** 2)) / case.tip_noise
        print(f"| {label} | {_pair(s.ilo)} | {_pair(s.co)} | {_pair(s.static)} | "
              f"{' / '.join(f'{r:.2f}' for r in s.ilo / s.static)} | {snr:.1f} |")
    missed = 0
    for key, limit in TARGETS.items():
        ok = summary[key] <= limit
        missed += not ok
        print(f"{'PASS' if ok else 'FAIL'}: {key} = {summary[key]:.4g} (target <= {limit:g})")
    return 1 if missed else 0


def _pair(values: np.ndarray) -> str:
    return " / ".join(f"{100 * v:.2f}" for v in values)


if __name__ == "__main__":
    sys.exit(main())

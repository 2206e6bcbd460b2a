"""Accuracy of the shipped example's generated C over its envelope, against the baselines.

The firmware folder of ``examples/paper_table1.yaml`` is generated and its host observer
replay built (the C API, float32, started at the first measured slider position). It
runs on FE truth trajectories of cases drawn inside the example's envelope but not in
its tuning set: payload 0.1–0.4 kg, Young's modulus ±10 %, tip-sensor noise 0–1e-4 m,
trapezoid moves of 0.3–0.6 m (either way) at 0.5–1 m/s and 2–100 m/s², Coulomb guide friction
0–0.6 N on half the cases, structural damping 0.005–0.05 N s/m², a 30-element truth
mesh (the tuning used 10) and new noise seeds; plus the cases of the issue's table
(nominal, noise 5e-5 / 1e-4 m, payload 0.12 kg, moves at 60 and 100 m/s²).

The motions a drive makes besides (issue 20), on arms drawn the same way and with their
own generator, so the draws above stay what they were (:func:`motion_cases`):
jerk-limited S-curves (point-to-point), reversing moves (2–4 legs, some with dwell, some
S-curves), scans (0.05–3 mm, 0.5–2 Hz up to 20–40 Hz, Coulomb friction 0.01–0.6 N) and
taps on the held slider (0.002–0.02 N s, some with 0.3–0.6 N of Coulomb friction); scan
amplitudes and tap impulses are log-uniform within equal log-strata of their ranges, so
the few draws span them. None of these is in the example's tuning set.

Each estimator's score is the normalized RMS error RMS(ŵ − w)/RMS(w) at 0.4 and 0.5 m
after t = 0.5 s (:mod:`tflm_codegen.firmware_sim.toolchain.accuracy`). It prints one row per
case, the geometric-mean ratios against the static estimate and the conventional
observer measured in the same run, overall and per class of motion (point_to_point,
reversing, scan, tap), the calibration of the error bars (measured RMS error against the
predicted σ of each case, :func:`_print_calibration`), PASS/FAIL against the targets of
issue 20 (:data:`TARGETS`, :data:`CLASS_LIMITS`), and exits with status 1 when one is
missed.

A second table (reported, not scored) shows where a normalized error stops being a
property of the estimator: gentle moves (0.5–1 m/s², 0.05–0.3 m) with the tip sensor at
its 1e-4 m limit, where the vibration is a few sensor σ. Its last column is the tip's
RMS vibration over σ_w; the static estimate's error there is about σ_w / RMS(w(L)) and
the ILO's a fixed share of it.

Run: ``python3 benchmarks/accuracy.py [--cases N] [--workers W]`` (~1 min for 68 cases on 2 cores).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import Motion, MoveConfig, ScanConfig, TapConfig
from tflm_codegen.design.error_bars import error_bars
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import programs
from tflm_codegen.firmware_sim.toolchain.accuracy import score_case, summarize
from tflm_codegen.sim.executor import open_executor
from tflm_codegen.sim.motion import move_duration
from tflm_codegen.sim.scenario_set import ScenarioCase, simulate_cases

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
TARGETS = {"gmean_ilo_static": 0.5, "worst_ilo_static": 1.0, "gmean_ilo_co": 0.5}
"""Upper limits over every case (issue 20; the CO's from issue 9): geometric mean and worst
ILO/static, geometric mean ILO/CO."""
CLASS_LIMITS = {"point_to_point": 0.05, "reversing": 0.05, "scan": 0.15, "tap": 0.15}
"""Largest ILO error (normalized RMS) allowed in each class of motion (issue 20)."""
CALIBRATION_FACTOR = 2.0
"""An error bar is calibrated on a case when measured / predicted lies within this factor."""
SEED = 20261216
TRUTH_ELEMENTS = 30
CLASSES = ("point_to_point", "reversing", "scan", "tap")
"""Classes of motion of the per-class summary (:func:`motion_class`)."""
MOTION_COUNTS = {"s_curve": 6, "reversing": 10, "scan": 8, "tap": 4}
"""Cases of each kind drawn by :func:`motion_cases`."""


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


def _plant(rng: np.random.Generator, nominal, coulomb: tuple[float, float] | None):
    """An arm drawn inside the envelope; Coulomb friction uniform in ``coulomb`` (N) or 0."""
    return replace(nominal, payload_mass=rng.uniform(0.1, 0.4),
                   youngs_modulus=nominal.youngs_modulus * rng.uniform(0.9, 1.1),
                   structural_damping=rng.uniform(0.005, 0.05),
                   coulomb_friction=rng.uniform(*coulomb) if coulomb else 0.0,
                   fe_elements=TRUTH_ELEMENTS)


def _tip_noise(rng: np.random.Generator) -> float:
    """σ_w of a drawn case: 0, uniform up to 1e-4 m, or 1e-4 m."""
    return float(rng.choice([0.0, rng.uniform(0.0, 1e-4), 1e-4]))


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(np.exp(rng.uniform(np.log(low), np.log(high))))


def _log_stratum(rng: np.random.Generator, low: float, high: float, i: int, n: int) -> float:
    """Log-uniform in the i-th of n equal log-strata of [low, high] (n draws span it)."""
    ratio = high / low
    return _log_uniform(rng, low * ratio ** (i / n), low * ratio ** ((i + 1) / n))


def drawn_cases(config, count: int) -> list[tuple[str, ScenarioCase]]:
    """``count`` cases drawn uniformly (log-uniform acceleration) inside the envelope."""
    rng = np.random.default_rng(SEED)
    nominal = config.plant
    cases = []
    for i in range(count):
        plant = _plant(rng, nominal, (0.0, 0.6) if i % 2 else None)
        move = MoveConfig(distance=rng.uniform(0.3, 0.6) * rng.choice([-1.0, 1.0]),
                          velocity=rng.uniform(0.5, 1.0),
                          acceleration=_log_uniform(rng, 2.0, 100.0))
        case = ScenarioCase(plant, move, _tip_noise(rng), SEED + 100 + i)
        cases.append((case.label(nominal), case))
    return cases


def _short(value: float) -> float:
    """``value`` to 3 significant digits (readable labels)."""
    return float(f"{value:.3g}")


def _point_to_point(rng: np.random.Generator, distance: tuple[float, float], jerk: bool,
                    legs: int, dwell: float, duration: float) -> MoveConfig:
    """A move at 0.5–1 m/s and 5–100 m/s² (jerk: ramps of 5–50 ms), either way; its
    distance halved until all legs end 0.2 s before ``duration``."""
    velocity, acceleration = _short(rng.uniform(0.5, 1.0)), _short(_log_uniform(rng, 5.0, 100.0))
    move = MoveConfig(distance=_short(rng.uniform(*distance) * rng.choice([-1.0, 1.0])),
                      velocity=velocity, acceleration=acceleration,
                      jerk=_short(acceleration / rng.uniform(0.005, 0.05)) if jerk else None,
                      legs=legs, dwell=dwell)
    while move_duration(move) > duration - 0.2:
        move = replace(move, distance=_short(move.distance / 2.0))
    return move


def motion_cases(config) -> list[tuple[str, ScenarioCase]]:
    """The motions besides trapezoids (:data:`MOTION_COUNTS`), on drawn arms."""
    rng = np.random.default_rng(SEED + 20)
    nominal, duration = config.plant, config.scenario.duration
    drawn: list[tuple[Motion, tuple[float, float] | None]] = []
    for _ in range(MOTION_COUNTS["s_curve"]):
        drawn.append((_point_to_point(rng, (0.3, 0.6), True, 1, 0.0, duration), None))
    for i in range(MOTION_COUNTS["reversing"]):
        dwell = _short(rng.uniform(0.05, 0.2)) if i % 2 else 0.0
        move = _point_to_point(rng, (0.1, 0.3), i % 3 == 0, int(rng.integers(2, 5)), dwell,
                               duration)
        drawn.append((move, (0.0, 0.6) if i % 4 == 1 else None))
    for i in range(MOTION_COUNTS["scan"]):
        scan = ScanConfig(amplitude=_short(_log_stratum(rng, 0.05e-3, 3e-3, i,
                                                        MOTION_COUNTS["scan"])),
                          start_frequency=_short(rng.uniform(0.5, 2.0)),
                          end_frequency=_short(rng.uniform(20.0, 40.0)))
        drawn.append((scan, (0.01, 0.6)))
    for i in range(MOTION_COUNTS["tap"]):
        impulse = _log_stratum(rng, 0.002, 0.02, i, MOTION_COUNTS["tap"])
        tap = TapConfig(impulse=_short(impulse * rng.choice([-1.0, 1.0])),
                        time=_short(rng.uniform(0.6, 1.2)))
        drawn.append((tap, (0.3, 0.6) if i % 2 else None))
    cases = []
    for i, (motion, coulomb) in enumerate(drawn):
        case = ScenarioCase(_plant(rng, nominal, coulomb), motion, _tip_noise(rng),
                            SEED + 1000 + i)
        cases.append((case.label(nominal), case))
    return cases


def motion_class(case: ScenarioCase) -> str:
    """``point_to_point`` (one leg), ``reversing`` (more), ``scan`` or ``tap``."""
    move = case.move
    if isinstance(move, MoveConfig):
        return "reversing" if move.legs > 1 else "point_to_point"
    return move.kind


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
    parser.add_argument("--config", type=Path, default=EXAMPLE,
                        help="the config whose generated C is scored (default the shipped "
                             "example; the cases are drawn around its plant)")
    parser.add_argument("--workers", type=int, default=None,
                        help="Dask workers for the truth runs (default one per CPU)")
    args = parser.parse_args(argv)
    config = load_config(args.config)
    design = design_observer(config)
    cases = issue_cases(config) + drawn_cases(config, args.cases) + motion_cases(config)
    gentle = gentle_cases(config)
    executor = open_executor(None, args.workers)
    try:
        truths = simulate_cases(config, [case for _, case in cases + gentle], executor)
    finally:
        executor.close()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        out = work / "out"
        generate(args.config, out)
        executable = programs.build_host(programs.OBSERVER_REPLAY, out, work / "host")
        every = [score_case(config, design, executable, work, truth, 0.5) for truth in truths]
    scores, gentle_scores = every[:len(cases)], every[len(cases):]
    print(f"accuracy of {args.config.name}'s generated C (host build), normalized RMS error at "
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
    point_to_point = summarize(scores[:len(issue_cases(config)) + args.cases])
    print(f"of them the {len(issue_cases(config)) + args.cases} point-to-point cases of issue 9 "
          f"(its table and the drawn ones): geometric mean ILO/static "
          f"{point_to_point['gmean_ilo_static']:.3f}, worst "
          f"{point_to_point['worst_ilo_static']:.3f}; geometric mean ILO/CO "
          f"{point_to_point['gmean_ilo_co']:.3f}; largest ILO error "
          f"{100 * point_to_point['max_ilo']:.2f} % (static: "
          f"{100 * point_to_point['max_static']:.2f} %)")
    classes = _print_classes(cases, scores)
    _print_calibration(config, design, cases, scores)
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
    checks = [(key, summary[key], limit) for key, limit in TARGETS.items()]
    checks += [(f"max_ilo[{name}]", classes[name]["max_ilo"], CLASS_LIMITS[name])
               for name in CLASSES if name in classes]
    for key, value, limit in checks:
        ok = value <= limit
        missed += not ok
        print(f"{'PASS' if ok else 'FAIL'}: {key} = {value:.4g} (target <= {limit:g})")
    return 1 if missed else 0


def _print_calibration(config, design, cases: list[tuple[str, ScenarioCase]],
                       scores: list) -> None:
    """Measured RMS error of the ILO at each point against its error bar on that case.

    The predicted σ of a case is the sensor-noise part of the error bar
    (:mod:`tflm_codegen.design.error_bars`) at the case's own sensor noise: the design's
    noise gains times the scenario's σ_Z and the case's σ_w, root sum of squares. Cases
    outside :data:`CALIBRATION_FACTOR` are listed: above it the model's error (an
    off-nominal arm, friction, a motion or blow the model does not know) dominates the
    noise, which no error bar of the design holds.
    """
    bars = error_bars(config, design)
    gains = bars.noise_gain[3:]                        # the rows of the points
    sigma_z = config.scenario.noise.slider_position
    print(f"\nerror bars: the design's sigma at its sensor specs "
          f"({bars.sensor_sigma[0]:g} / {bars.sensor_sigma[1]:g} m): "
          f"{' / '.join(f'{1e6 * v:.1f}' for v in bars.sigma[3:])} um; per case, the measured "
          f"RMS error against the sensor part at the case's noise (sigma_Z {sigma_z:g} m, "
          "its sigma_w)")
    print(f"| class | cases x points | within x{CALIBRATION_FACTOR:g} | above (model error) | "
          "below | median measured / predicted |\n|---|---:|---:|---:|---:|---:|")
    outside = []
    for name in CLASSES:
        ratios = []
        for (label, case), score in zip(cases, scores, strict=True):
            if motion_class(case) != name:
                continue
            predicted = np.hypot(gains[:, 0] * sigma_z, gains[:, 1] * case.tip_noise)
            ratio = score.ilo_rms / predicted
            ratios.append(ratio)
            if np.any(np.abs(np.log(ratio)) > np.log(CALIBRATION_FACTOR)):
                outside.append((label, score.ilo_rms, predicted))
        if ratios:
            r = np.concatenate(ratios)
            within = int(np.count_nonzero(np.abs(np.log(r)) <= np.log(CALIBRATION_FACTOR)))
            print(f"| {name} | {r.size} | {within} | "
                  f"{int(np.count_nonzero(r > CALIBRATION_FACTOR))} | "
                  f"{int(np.count_nonzero(r < 1 / CALIBRATION_FACTOR))} | {np.median(r):.2f} |")
    print(f"\ncases outside x{CALIBRATION_FACTOR:g} (RMS error measured / predicted, um, "
          "per point)")
    for label, measured, predicted in outside:
        print(f"  {label}: " + ", ".join(f"{1e6 * m:.3g} / {1e6 * p:.3g}"
                                          for m, p in zip(measured, predicted, strict=True)))


def _print_classes(cases: list[tuple[str, ScenarioCase]],
                   scores: list) -> dict[str, dict[str, float]]:
    """Print the summary of each class of motion (:data:`CLASSES`) that has cases; return
    them by class (:func:`summarize`)."""
    print("\nper class of motion (the targets above are of all cases)")
    print("| class | cases | geometric mean ILO / static | worst ILO / static | geometric mean "
          "ILO / CO | largest ILO % | largest static % |\n|---|---:|---:|---:|---:|---:|---:|")
    classes = {}
    for name in CLASSES:
        picked = [s for (_, case), s in zip(cases, scores, strict=True)
                  if motion_class(case) == name]
        if picked:
            part = classes[name] = summarize(picked)
            print(f"| {name} | {len(picked)} | {part['gmean_ilo_static']:.3f} | "
                  f"{part['worst_ilo_static']:.3f} | {part['gmean_ilo_co']:.3f} | "
                  f"{100 * part['max_ilo']:.2f} | {100 * part['max_static']:.2f} |")
    return classes


def _pair(values: np.ndarray) -> str:
    return " / ".join(f"{100 * v:.2f}" for v in values)


if __name__ == "__main__":
    sys.exit(main())

"""Robustness maps: the error of ILO, CO and the static estimate off the nominal arm.

Four sweeps (six with scans and taps), one parameter at a time around the config's
scenario (everything else nominal): payload mass, Young's modulus (stiffness tolerance),
tip-sensor noise and move aggressiveness (point-to-point moves of increasing
acceleration). The levels span the envelope of ``tuning.scenarios`` when the config has
one (:data:`LEVELS` points between its smallest and largest level; its own point-to-point
moves), else a default envelope around the nominal arm: payload ×0.5–×2, E ±10 %, σ_w up
to 1e-4 m, 2–100 m/s². The set's scans and taps, when it has any, are a sweep each: by
amplitude and by impulse.

Every level is one closed-loop run of the FE truth (a map over the executor); the score
is the normalized RMS error RMS(e)/RMS(w) from ``scenario.metrics_start`` on, averaged
over ``observer.points``. The observers keep the nominal design: this is what the
shipped gains do when the arm is not the one they were designed for.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from operator import attrgetter
from typing import Any

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.motion import Motion, MoveConfig, ScanConfig, TapConfig
from tflm_codegen.design.observer import ObserverDesign, conventional_design
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.executor import Executor
from tflm_codegen.sim.scenario import Trajectory, estimate, scored_rows
from tflm_codegen.sim.scenario_set import ScenarioCase, simulate_cases

__all__ = ["LEVELS", "Sweep", "robustness_markdown", "robustness_png", "run_sweeps"]

LEVELS = 5
"""Levels per sweep between the envelope's extremes."""

_DEFAULT_MOVES = tuple(MoveConfig(distance=0.5, velocity=v, acceleration=a)
                       for v, a in ((0.5, 2.0), (1.0, 10.0), (1.0, 30.0), (1.0, 60.0),
                                    (1.0, 100.0)))
_MOTION_SWEEPS = ((MoveConfig, "move acceleration", "m/s²", "acceleration"),
                  (ScanConfig, "scan amplitude", "m", "amplitude"),
                  (TapConfig, "tap impulse", "N s", "impulse"))
"""(motion type, sweep, unit, the level's field) of the motion sweeps."""
ESTIMATORS = ("ILO", "CO", "static")


@dataclass(frozen=True)
class Sweep:
    """One sweep: its parameter, levels and the scores of each estimator.

    Attributes
    ----------
    name, unit : str
        Parameter and its unit (e.g. ``payload mass``, ``kg``).
    levels : ndarray (k,)
    errors : dict of str to ndarray (k,)
        Normalized RMS error (mean over the points) of ``ILO``, ``CO`` and ``static``.
    """

    name: str
    unit: str
    levels: np.ndarray
    errors: dict[str, np.ndarray]


def _span(levels: tuple[float, ...] | None, default: np.ndarray) -> np.ndarray:
    if not levels or min(levels) == max(levels):
        return default
    return np.linspace(min(levels), max(levels), LEVELS)


def _cases(config: Config) -> list[tuple[str, str, float, ScenarioCase]]:
    """(sweep, unit, level, case) of every run."""
    plant, spec = config.plant, config.tuning.scenarios
    seed = config.scenario.noise.seed
    base = ScenarioCase(plant=plant, move=None, tip_noise=config.scenario.noise.tip_deflection,
                        seed=seed)
    noise_top = max(spec.tip_noise) if spec and max(spec.tip_noise) > 0 else (
        config.observer.noise.tip_deflection if config.observer.noise else 1e-4)
    runs = []
    for m in _span(spec.payload_mass if spec else None,
                   plant.payload_mass * np.array([0.5, 0.75, 1.0, 1.5, 2.0])):
        runs.append(("payload mass", "kg", float(m),
                     replace(base, plant=replace(plant, payload_mass=float(m)))))
    for e in _span(spec.youngs_modulus_scale if spec else None, np.linspace(0.9, 1.1, LEVELS)):
        runs.append(("Young's modulus", "x nominal", float(e),
                     replace(base, plant=replace(plant,
                                                 youngs_modulus=plant.youngs_modulus * e))))
    for i, sigma in enumerate(np.linspace(0.0, noise_top, LEVELS)):
        runs.append(("tip-sensor noise", "m", float(sigma),
                     replace(base, tip_noise=float(sigma), seed=seed + i)))
    for name, unit, level, move in _motion_levels(spec.moves if spec else None):
        runs.append((name, unit, level, replace(base, move=move)))
    return runs


def _motion_levels(moves: tuple[Motion, ...] | None) -> list[tuple[str, str, float, Motion]]:
    """(sweep, unit, level, motion) of the motion sweeps: point-to-point moves by
    acceleration (default :data:`_DEFAULT_MOVES`), scans by amplitude, taps by impulse."""
    levels = []
    for kind, name, unit, key in _MOTION_SWEEPS:
        picked = [m for m in moves or () if isinstance(m, kind)]
        if kind is MoveConfig and not picked:
            picked = list(_DEFAULT_MOVES)
        levels += [(name, unit, getattr(m, key), m) for m in sorted(picked, key=attrgetter(key))]
    return levels


def run_sweeps(config: Config, design: ObserverDesign, executor: Executor | None = None,
               progress: Callable[[str, int, int], None] | None = None) -> list[Sweep]:
    """Simulate every level of the sweeps and score ILO, CO and the static estimate.

    ``progress(what, done, total)`` counts the levels ``simulated``, then those ``scored``
    (each phase starts with ``done = 0``).
    """
    runs = _cases(config)
    count = progress or _quiet
    count("simulated", 0, len(runs))
    trajectories = simulate_cases(config, [case for *_, case in runs], executor,
                                  lambda k: count("simulated", k, len(runs)))
    scores = _score_levels(config, design, trajectories, count)
    sweeps = []
    for name in dict.fromkeys(r[0] for r in runs):
        picked = [(r, s) for r, s in zip(runs, scores, strict=True) if r[0] == name]
        sweeps.append(Sweep(name=name, unit=picked[0][0][1],
                            levels=np.array([r[2] for r, _ in picked]),
                            errors={k: np.array([s[k] for _, s in picked])
                                    for k in ESTIMATORS}))
    return sweeps


def _quiet(what: str, done: int, total: int) -> None:
    return None


def _score_levels(config: Config, design: ObserverDesign, trajectories: list[Trajectory],
                  count: Callable[[str, int, int], None]) -> list[dict[str, float]]:
    """:func:`_scores` of each level's run, counted as ``scored``."""
    conventional = conventional_design(config, design)
    count("scored", 0, len(trajectories))
    scores = []
    for truth in trajectories:
        scores.append(_scores(config, design, conventional, truth))
        count("scored", len(scores), len(trajectories))
    return scores


def _scores(config: Config, design: ObserverDesign, conventional: ObserverDesign,
            truth: Trajectory) -> dict[str, float]:
    points, start = config.observer.points, config.scenario.observer_start
    scored = scored_rows(truth.time, config.scenario.metrics_start,
                         config.observer.sample_time)
    true = truth.deflection[scored]
    estimates = {"ILO": estimate(design, truth, points, start).deflection,
                 "CO": estimate(conventional, truth, points, start).deflection,
                 "static": static_deflection(config, truth)}
    return {name: float(np.mean(np.sqrt(np.mean((est[scored] - true) ** 2, axis=0))
                                / np.sqrt(np.mean(true**2, axis=0))))
            for name, est in estimates.items()}


def robustness_markdown(sweeps: list[Sweep]) -> list[str]:
    """The robustness section of ``report.md``: one table row per level."""
    lines = ["| parameter | level | ILO % | CO % | static % | ILO / static |",
             "|---|---:|---:|---:|---:|---:|"]
    for sweep in sweeps:
        for i, level in enumerate(sweep.levels):
            e = {k: v[i] for k, v in sweep.errors.items()}
            lines.append(f"| {sweep.name} ({sweep.unit}) | {level:.4g} | {100 * e['ILO']:.3g} "
                         f"| {100 * e['CO']:.3g} | {100 * e['static']:.3g} | "
                         f"{e['ILO'] / e['static']:.3g} |")
    lines += ["", "% = RMS(error) / RMS(deflection), mean over the points, from "
              "`scenario.metrics_start` on; one parameter off nominal at a time."]
    return lines


def robustness_png(sweeps: list[Sweep], caption: str) -> bytes:
    """The sweeps side by side, normalized error on a log axis."""
    from tflm_codegen.report.figures import figure, png

    fig, axes = figure(len(sweeps), caption, columns=2)
    styles: dict[str, dict[str, Any]] = {
        "ILO": {"color": "tab:blue", "marker": "o"},
        "CO": {"color": "tab:orange", "marker": "s", "linestyle": "--"},
        "static": {"color": "tab:green", "marker": "^", "linestyle": ":"}}
    for ax, sweep in zip(axes, sweeps, strict=False):
        for name in ESTIMATORS:
            ax.plot(sweep.levels, 100 * sweep.errors[name], label=name, **styles[name])
        ax.set_yscale("log")
        ax.set_xlabel(f"{sweep.name} ({sweep.unit})")
        ax.set_ylabel("RMS error / RMS w (%)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="small")
    return png(fig)

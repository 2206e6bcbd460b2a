"""Designs for stick-slip and taps (issue 20 item 2), on the accuracy benchmark's cases.

Each candidate observer runs (the float64 reference, which gives the generated C's
figures to the printed digits) on the 68 truth runs of ``benchmarks/accuracy.py``
(point-to-point, reversing, scan and tap classes; FE truth of 30 elements, none of them
in any candidate's tuning set). Printed per class: geometric mean and worst ILO/static,
largest ILO error, each next to the shipped design measured in the same run.

Candidates (the weights are the results stated; the shipped example's model and noise):

* ``shipped``: ``examples/paper_table1.yaml`` as it is, with its gain schedule
  (``observer.schedule``): the Kalman gain L = (1 − β) L_moving + β L_slow, β falling
  linearly from 1 at |dẐ/dt| = 0.01 m/s to 0 at 0.03 m/s, from the estimate before the
  step (:class:`tflm_codegen.design.discretize.GainBlend`);
* ``moving gain alone``: ``observer.kalman``'s gain without the schedule (the design
  shipped until 2026-12-25, tuned on point-to-point moves);
* ``drift x8`` / ``drift x24``: that gain's force-disturbance random walk at 10 and 30
  N/s/√Hz;
* ``slow gain alone``: the schedule's slow gain, the weights ``tflm-codegen tune`` found
  (J 0.510, 39 s) with the example's ``tuning.scenarios.moves`` extended by ``{distance:
  0.2, velocity: 0.6, acceleration: 20, jerk: 1000, legs: 3}``, scans ``{kind: scan,
  amplitude: 1e-4 / 1e-3, start_frequency: 1, end_frequency: 30}`` and ``{kind: tap,
  impulse: 0.005, time: 0.8}`` (112 cases) and ``error_limit: 100`` (at 0.1 mm every
  estimator passes 100 %, and the soft limit then decides alone);
* ``three modes``: the moving gain's model with a third assumed mode (model.modes 3), its
  Kalman weight 1e-3 m/s²/√Hz (of 1e-4 .. 0.1, the best point-to-point score; none changed
  the taps by more than 0.8 points): whether the taps' error is the modes above the
  model's two;
* ``kinematic``: the slider as a kinematic chain (Z̈ = a, a a random walk of 2.5e4 m/s³/√Hz,
  the beam driven by a through its inertial coupling, the force not used), mode weights
  0.82 and 0.069 (Nelder–Mead on every fourth case of that set);
* ``switched``: the moving gain while |dẐ/dt| ≥ 0.02 m/s, the slow gain below (the gain
  set chosen each sample from the estimate before the step): the schedule with a jump.

Then the certificate of the shipped schedule (``tflm_codegen.design.schedule``): a common
quadratic Lyapunov function V = x̃ᵀ P x̃ of both gains' Φ = A_d − L C. With ‖Φ‖_P < 1 for
both, every blend ‖Φ(β)‖_P ≤ (1 − β) ‖Φ_moving‖_P + β ‖Φ_slow‖_P < 1 contracts too,
whatever the sequence of β: the error decays at least by that factor per sample, and
every state has a bound for unlimited operation (printed next to the moving gain's exact
one, ``tflm_codegen.design.bound``).

Run: ``python3 benchmarks/stick_slip_designs.py [--workers W]`` (~9 min on 2 busy cores).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.config.observer import KalmanConfig
from tflm_codegen.design.bound import design_bound
from tflm_codegen.design.observer import ObserverDesign, design_observer
from tflm_codegen.model.modal import ModalModel, build_model
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.executor import open_executor
from tflm_codegen.sim.scenario import Trajectory, estimate, initial_estimate
from tflm_codegen.sim.scenario_set import ScenarioCase, simulate_cases

KINEMATIC = KalmanConfig(force=1e-9, modes=(10**-0.0837, 10**-1.1591), force_drift=10**4.3936)
THIRD_MODE = 1e-3
"""Kalman weight of the ``three modes`` candidate's third mode, m/s²/√Hz."""
SWITCH_VELOCITY = 0.02
"""|dẐ/dt| in m/s below which the switched observer uses the slow gain."""

Estimator = Callable[[Trajectory], np.ndarray]
"""A candidate: the deflection estimates (N, n_points) of a truth run."""


def kinematic_model(config: Config) -> ModalModel:
    """The example's model with the slider as a kinematic chain: Z̈ = a (the last state,
    in the place of the force disturbance), q̈ = M_qq⁻¹ (K q + N q̇ − b a); no force input."""
    model = build_model(config.plant, config.model)
    n = model.modes
    Mqq, coupling = model.M[1:, 1:], model.M[1:, 0]
    A = np.zeros_like(model.A)
    A[:n + 1, n + 1:2 * n + 2] = np.eye(n + 1)
    A[n + 1, -1] = 1.0
    beam = slice(n + 2, 2 * n + 2)
    A[beam, 1:n + 1] = np.linalg.solve(Mqq, model.K[1:, 1:])
    A[beam, beam] = np.linalg.solve(Mqq, model.N[1:, 1:])
    A[beam, -1] = -np.linalg.solve(Mqq, coupling)
    return replace(model, A=A, B=np.zeros_like(model.B))


def fixed(config: Config, design: ObserverDesign) -> Estimator:
    return lambda truth: estimate(design, truth, config.observer.points, "measured").deflection


def switched(config: Config, moving: ObserverDesign, slow: ObserverDesign) -> Estimator:
    """The gains of ``slow`` while |dẐ/dt| of the estimate is below :data:`SWITCH_VELOCITY`."""
    model = moving.model
    rows = model.deflection_rows(config.observer.points)

    def run(truth: Trajectory) -> np.ndarray:
        x = initial_estimate(model.state_dim, truth.measurements[0], "measured")
        out = np.empty((truth.steps, rows.shape[0]))
        for k in range(truth.steps):
            out[k] = rows @ x
            d = slow.discrete if abs(model.velocity_row @ x) < SWITCH_VELOCITY \
                else moving.discrete
            x = d.Phi @ x + d.Gamma_u * truth.force[k] + d.Gamma_y @ truth.measurements[k]
        return out
    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None,
                        help="Dask workers for the truth runs (default one per CPU)")
    args = parser.parse_args(argv)
    config = load_config(accuracy.EXAMPLE)
    shipped = design_observer(config)
    assert shipped.slow is not None, "the example has a gain schedule"
    moving, slow = shipped.without_schedule(), shipped.slow
    alone = replace(config, observer=replace(config.observer, schedule=None))
    three_modes = replace(alone, model=replace(config.model, modes=3))
    drift = {f"drift x{round(v / config.observer.kalman.force_drift)}": design_observer(
        alone, kalman=replace(config.observer.kalman, force_drift=v)) for v in (10.0, 30.0)}
    candidates: dict[str, Estimator] = {
        "shipped": fixed(config, shipped),
        "moving gain alone": fixed(config, moving),
        **{name: fixed(config, d) for name, d in drift.items()},
        "slow gain alone": fixed(config, slow),
        "three modes": fixed(three_modes, design_observer(three_modes, kalman=replace(
            config.observer.kalman, modes=(*config.observer.kalman.modes, THIRD_MODE)))),
        "kinematic": fixed(config, design_observer(alone, model=kinematic_model(config),
                                                   kalman=KINEMATIC)),
        "switched": switched(config, moving, slow),
    }
    cases, truths = accuracy_truths(config, args.workers)
    classes = [accuracy.motion_class(case) for _, case in cases]
    rows = [t.time >= 0.5 for t in truths]
    static = [nrms(static_deflection(config, t), t, r) for t, r in zip(truths, rows,
                                                                       strict=True)]
    results = {}
    for name, run in candidates.items():
        ilo = [nrms(run(t), t, r) for t, r in zip(truths, rows, strict=True)]
        results[name] = {c: summary([i for i, k in zip(ilo, classes, strict=True) if k == c],
                                     [s for s, k in zip(static, classes, strict=True) if k == c])
                         for c in accuracy.CLASSES}
    print(f"{len(cases)} cases x {len(config.observer.points)} points; per class: geometric "
          "mean ILO/static, worst ILO/static, largest ILO %; (x: ratio of the gmean to the "
          "shipped design's, same run)")
    print("| design | " + " | ".join(accuracy.CLASSES) + " |\n|---|" + "---|" * len(
        accuracy.CLASSES))
    for name, by_class in results.items():
        cells = [f"{g:.3f} / {w:.3f} / {100 * m:.2f} % (x{g / results['shipped'][c][0]:.2f})"
                 for c, (g, w, m) in by_class.items()]
        print(f"| {name} | " + " | ".join(cells) + " |")
    _print_certificate(config, shipped)
    return 0


def accuracy_truths(config: Config, workers: int | None
                    ) -> tuple[list[tuple[str, ScenarioCase]], list[Trajectory]]:
    """The 68 cases of ``benchmarks/accuracy.py`` (issue 9's, 34 drawn, the motions) and
    their FE truth runs (on ``workers`` Dask workers, default one per CPU)."""
    cases = (accuracy.issue_cases(config) + accuracy.drawn_cases(config, 34)
             + accuracy.motion_cases(config))
    executor = open_executor(None, workers)
    try:
        truths = simulate_cases(config, [case for _, case in cases], executor)
    finally:
        executor.close()
    return cases, truths


def _print_certificate(config: Config, shipped: ObserverDesign) -> None:
    certificate, slow = shipped.certificate, shipped.slow
    assert certificate is not None and slow is not None
    norms = certificate.norms
    radii = [shipped.spectral_radius, slow.spectral_radius]
    print(f"blend certificate: ||Phi||_P = {norms[0]:.4f} (moving), {norms[1]:.4f} "
          f"(slow); spectral radii {radii[0]:.4f}, {radii[1]:.4f}; cond(P) "
          f"{np.linalg.cond(certificate.P):.3g}: "
          + ("every blend contracts" if certificate.certified else "NO common P found"))
    if certificate.certified:
        bound = design_bound(config, shipped).state
        exact = design_bound(config, shipped.without_schedule()).state
        print("state bound of the blend (SI, state order): "
              + ", ".join(f"{b:.3g}" for b in bound)
              + "; over the moving gain's exact bound: "
              + ", ".join(f"{b / e:.3g}" for b, e in zip(bound, exact, strict=True)))


def nrms(estimated: np.ndarray, truth: Trajectory, rows: np.ndarray) -> np.ndarray:
    true = truth.deflection[rows]
    return (np.sqrt(np.mean((estimated[rows] - true) ** 2, axis=0))
            / np.sqrt(np.mean(true**2, axis=0)))


def summary(ilo: list[np.ndarray], static: list[np.ndarray]) -> tuple[float, float, float]:
    """Geometric mean and worst ILO/static, largest ILO error, over cases and points."""
    ratio = np.concatenate(ilo) / np.concatenate(static)
    return float(np.exp(np.mean(np.log(ratio)))), float(ratio.max()), float(
        np.concatenate(ilo).max())


if __name__ == "__main__":
    sys.exit(main())

"""Accuracy of the generated C against the FE truth, next to the sceptic's baselines.

The generated folder's host observer replay (``ports/host/<name>_replay.c``, the C API
``<name>_init`` / ``<name>_step`` / ``<name>_estimate``, float32) runs on the sensor
samples and forces of a truth trajectory, started at the first measured slider position
as firmware would. ``<name>_estimate`` after the step of sample k is x̂[k+1], the
estimate for t_{k+1}; it is scored against the truth at t_{k+1}. Next to it, on the same
run: the conventional observer (CO, Python float64, no tip feedback, also started at the
measured position) and the static estimate (measured tip × φ₁(x)/φ₁(L)).

The score of each estimator at each point is the normalized RMS error
RMS(ŵ − w)/RMS(w) over t ≥ ``start`` (the issue's figure of merit).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.design.observer import ObserverDesign, conventional_design
from tflm_codegen.firmware_sim.toolchain import programs, replay
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.scenario import Trajectory, estimate, scored_rows

__all__ = ["CaseScore", "score_case", "summarize"]


@dataclass(frozen=True)
class CaseScore:
    """Normalized RMS errors (one value per point) of the three estimators on one run, and
    the ILO's RMS error itself (m per point: what an error bar predicts)."""

    ilo: np.ndarray
    co: np.ndarray
    static: np.ndarray
    ilo_rms: np.ndarray


def _nrms(estimated: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((estimated - truth) ** 2, axis=0)) / np.sqrt(np.mean(truth**2,
                                                                                axis=0))


def score_case(config: Config, design: ObserverDesign, executable: Path, work: Path,
               truth: Trajectory, start: float) -> CaseScore:
    """Run the C replay ``executable`` on ``truth`` and score it with the baselines."""
    records = np.column_stack((truth.force, truth.measurements))
    path = replay.write_input(work / "accuracy_input.bin", float(truth.measurements[0, 0]),
                              records)
    output = replay.parse_output(programs.run_host(executable, [path]), design.model.state_dim)
    ilo = output.estimates[:-1, 3:].astype(float)          # x̂[k+1] for t_1 .. t_{N-1}
    first = max(1, int(np.argmax(scored_rows(truth.time, start, config.observer.sample_time))))
    scored = slice(first, truth.steps)
    true = truth.deflection[scored]
    co = estimate(conventional_design(config, design), truth, config.observer.points,
                  "measured").deflection
    ilo_error = ilo[first - 1:] - true
    return CaseScore(ilo=_nrms(ilo[first - 1:], true), co=_nrms(co[scored], true),
                     static=_nrms(static_deflection(config, truth)[scored], true),
                     ilo_rms=np.sqrt(np.mean(ilo_error**2, axis=0)))


def summarize(scores: list[CaseScore]) -> dict[str, float]:
    """Geometric means and extremes over every case and point.

    Keys: ``gmean_ilo_static``, ``worst_ilo_static``, ``gmean_ilo_co``, ``max_ilo``
    (normalized RMS, 1 = 100 %), ``max_static``.
    """
    ilo = np.concatenate([s.ilo for s in scores])
    co = np.concatenate([s.co for s in scores])
    static = np.concatenate([s.static for s in scores])
    return {"gmean_ilo_static": float(np.exp(np.mean(np.log(ilo / static)))),
            "worst_ilo_static": float(np.max(ilo / static)),
            "gmean_ilo_co": float(np.exp(np.mean(np.log(ilo / co)))),
            "max_ilo": float(ilo.max()), "max_static": float(static.max())}

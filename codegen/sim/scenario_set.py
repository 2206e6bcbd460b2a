"""Scenario sets: the config's scenario on off-nominal arms, with other noise and moves.

A set (``tuning.scenarios``, :class:`~tflm_codegen.config.tuning.ScenarioSetConfig`) is the
Cartesian product of its levels. Each :class:`ScenarioCase` runs the config's closed loop
(controller, duration, slider noise; :class:`~tflm_codegen.sim.scenario.ClosedLoop`) on a
truth plant that differs from the nominal ``plant``; the controller and every observer
keep the nominal plant. Each case has its own noise seed (``scenario.noise.seed`` + its
index), so noise levels are not one draw scaled.

:func:`simulate_cases` is a map over independent simulations; it runs on an executor
(:mod:`tflm_codegen.sim.executor`), in this process or on Dask workers.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.motion import Motion
from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.config.tuning import ScenarioSetConfig
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.executor import Executor, InProcess
from tflm_codegen.sim.scenario import Trajectory, simulate_truth

__all__ = ["ScenarioCase", "ScenarioData", "case_config", "expand", "simulate_case",
           "simulate_cases", "stack"]


@dataclass(frozen=True)
class ScenarioCase:
    """One scenario of a set.

    Attributes
    ----------
    plant : PlantConfig
        The truth plant.
    move : Motion or None
        The motion: a point-to-point move, a scan or a tap (None: the config's move).
    tip_noise : float
        σ of the tip-deflection sensor, m.
    seed : int
        Noise seed.
    """

    plant: PlantConfig
    move: Motion | None
    tip_noise: float
    seed: int

    def label(self, nominal: PlantConfig) -> str:
        """Short description, e.g. ``m_t 0.1 kg, E x1.1, F_c 0.6 N, sigma_w 0.0001 m, scan 1 mm
        0.5-30 Hz`` (the motion's :meth:`label`)."""
        parts = [f"m_t {self.plant.payload_mass:g} kg",
                 f"E x{self.plant.youngs_modulus / nominal.youngs_modulus:.3g}"]
        if self.plant.structural_damping != nominal.structural_damping:
            parts.append(f"mu_s {self.plant.structural_damping:g}")
        if self.plant.coulomb_friction:
            parts.append(f"F_c {self.plant.coulomb_friction:g} N")
        parts.append(f"sigma_w {self.tip_noise:g} m")
        if self.move is not None:
            parts.append(self.move.label())
        return ", ".join(parts)


def expand(config: Config, spec: ScenarioSetConfig) -> list[ScenarioCase]:
    """The cases of ``spec`` (product order: payload, E, damping, friction, noise, move)."""
    nominal = config.plant
    moves: Sequence[Motion | None] = spec.moves or (None,)
    cases = []
    for index, (payload, e_scale, damping, friction, noise, move) in enumerate(
            itertools.product(spec.payload_mass, spec.youngs_modulus_scale,
                              spec.structural_damping, spec.coulomb_friction, spec.tip_noise,
                              moves)):
        plant = replace(nominal, payload_mass=payload,
                        youngs_modulus=nominal.youngs_modulus * e_scale,
                        structural_damping=damping, coulomb_friction=friction,
                        fe_elements=spec.fe_elements)
        cases.append(ScenarioCase(plant=plant, move=move, tip_noise=noise,
                                  seed=config.scenario.noise.seed + index))
    return cases


def case_config(config: Config, case: ScenarioCase) -> Config:
    """The config whose scenario runs ``case`` (plant and observer stay nominal; the case's
    plant is the arm simulated, so a ``scenario.truth`` of the config does not apply)."""
    sc = config.scenario
    noise = replace(sc.noise, tip_deflection=case.tip_noise, seed=case.seed)
    move = case.move if case.move is not None else sc.move
    return replace(config, scenario=replace(sc, noise=noise, move=move, truth=None))


def simulate_case(config: Config, case: ScenarioCase) -> Trajectory:
    """The truth trajectory of one case (its own FE plant, the nominal controller)."""
    plant = FEPlant(case.plant, config.observer.sample_time)
    return simulate_truth(case_config(config, case), plant)


def simulate_cases(config: Config, cases: Sequence[ScenarioCase],
                   executor: Executor | None = None,
                   done: Callable[[int], None] | None = None) -> list[Trajectory]:
    """:func:`simulate_case` of every case, mapped over ``executor`` (default in-process);
    ``done(k)`` when ``k`` cases are simulated."""
    executor = executor or InProcess()
    return executor.map(simulate_case, [(config, case) for case in cases], done)


@dataclass(frozen=True)
class ScenarioData:
    """The trajectories of a set stacked for batched observers (S scenarios, N samples).

    Attributes
    ----------
    force : ndarray (S, N)
    measurements : ndarray (S, N, 2)
    tip_deflection : ndarray (S, N)
    deflection : ndarray (S, N, n_points)
    time : ndarray (N,)
    """

    force: np.ndarray
    measurements: np.ndarray
    tip_deflection: np.ndarray
    deflection: np.ndarray
    time: np.ndarray

    @property
    def size(self) -> int:
        return int(self.force.shape[0])


def stack(trajectories: Sequence[Trajectory]) -> ScenarioData:
    """Stack trajectories of equal length (one scenario each)."""
    return ScenarioData(
        force=np.stack([t.force for t in trajectories]),
        measurements=np.stack([t.measurements for t in trajectories]),
        tip_deflection=np.stack([t.tip_deflection for t in trajectories]),
        deflection=np.stack([t.deflection for t in trajectories]),
        time=trajectories[0].time,
    )

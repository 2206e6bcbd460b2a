"""The Python API of tflm-codegen: what the commands do, as functions.

Load a config, design the observer, check it, write the firmware folder, tune the gains
and simulate the config's scenario, from a script or a notebook::

    from tflm_codegen import api

    config = api.loads_config(api.example_config())
    report = api.check(config)            # the dict of ``tflm-codegen check --json``
    api.generate(config, "out/tflm")      # the folder of ``tflm-codegen CONFIG -o out/tflm``

Each function is a thin wrapper over the stage that the command line calls, so a script
and the command give the same numbers and the same files. Errors are the command line's:
:class:`~tflm_codegen.errors.ConfigError` (a bad config or argument, one line naming the
key), :class:`~tflm_codegen.errors.DesignError` (a refused design), both
:class:`~tflm_codegen.errors.TflmError`.

Conventions (as everywhere in tflm-codegen): SI units (m, kg, N, s, Pa); the observer
state is x = [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt] (then the force disturbance d with
``model.force_disturbance`` and the tip-sensor bias b with ``model.tip_bias``); sample k
is taken at t_k = k T; an estimate at t_k is x̂[k], the predictor state before it consumes
sample k.

Importing this module is light (no NumPy, SciPy or CasADi); each function imports the
stages it needs when it is called. ``import tflm_codegen`` does not import this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Mapping
    from os import PathLike

    import numpy as np

    from tflm_codegen.config.document import Config
    from tflm_codegen.design.observer import ObserverDesign
    from tflm_codegen.sim.scenario import Estimates, Trajectory
    from tflm_codegen.tuning.tune import TuningResult

from tflm_codegen.errors import ConfigError, DesignError, TflmError

__all__ = ["Config", "ConfigError", "DesignError", "Estimates", "ObserverDesign", "Simulation",
           "TflmError", "Trajectory", "TuningResult", "check", "config_from_dict", "design",
           "example_config", "generate", "load_config", "loads_config", "read_yaml",
           "simulate", "tune"]

_TYPES = {
    "Config": "tflm_codegen.config.document",
    "ObserverDesign": "tflm_codegen.design.observer",
    "TuningResult": "tflm_codegen.tuning.tune",
    "Trajectory": "tflm_codegen.sim.scenario",
    "Estimates": "tflm_codegen.sim.scenario",
}
"""The classes the functions return, imported from their stage on first use
(``api.ObserverDesign``), so that importing this module stays light."""


def __getattr__(name: str) -> Any:
    if name in _TYPES:
        import importlib

        return getattr(importlib.import_module(_TYPES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

EXAMPLES = ("paper_table1", "paper_section4")
"""The shipped example configs (:func:`example_config`)."""


def example_config(name: str = "paper_table1") -> str:
    """The text of a shipped example config.

    Parameters
    ----------
    name : str, optional
        ``paper_table1`` (default): the arm of the paper's Table 1 with the recommended
        design, every key commented, the file that ``tflm-codegen init`` writes;
        ``paper_section4``: the paper's section 4 as printed.

    Returns
    -------
    str
        The YAML text (UTF-8 decoded), e.g. for :func:`loads_config` or to write to a file.

    Raises
    ------
    ConfigError
        ``name`` is not a shipped example.
    """
    from tflm_codegen.emit.resources import example_dir

    if name not in EXAMPLES:
        raise ConfigError("name", f"{name!r} is not a shipped example",
                          f"one of {', '.join(EXAMPLES)} is allowed")
    return (example_dir() / f"{name}.yaml").read_text(encoding="utf-8")


def load_config(path: str | PathLike[str]) -> Config:
    """Read and validate a ``gains.yaml`` file, as every command does.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    Config
        The validated config (frozen dataclasses, SI values; ``config.config_hash`` is the
        hash the firmware reports).

    Raises
    ------
    ConfigError
        The file is unreadable, is not valid YAML (line and column given) or holds an
        invalid value (its dotted key path given), e.g. ``observer.points[1]: 0.7 m is
        outside the beam; 0 < x_l <= plant.length = 0.635 m is allowed``.
    """
    from tflm_codegen.config.document import load_config as _load_config

    return _load_config(Path(path))


def loads_config(text: str) -> Config:
    """Validate the text of a ``gains.yaml`` (as :func:`load_config` a file).

    Parameters
    ----------
    text : str
        YAML text, e.g. :func:`example_config`.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        As :func:`load_config`; a YAML error is named ``<text>`` instead of a path.
    """
    return config_from_dict(read_yaml(text))


def read_yaml(text: str) -> Any:
    """The plain values of a ``gains.yaml`` text, as tflm-codegen reads them; not validated.

    YAML 1.2 floats: ``197e9`` is the float 1.97e11 (PyYAML's ``yaml.safe_load``, YAML
    1.1, reads it as the string ``'197e9'``); a duplicate key is an error. Edit the values
    and validate them with :func:`config_from_dict`.

    Parameters
    ----------
    text : str
        YAML text.

    Returns
    -------
    dict
        Nested dicts and lists of str, int, float, bool and None (for a config).

    Raises
    ------
    ConfigError
        The text is not valid YAML (line and column given) or has a duplicate key.
    """
    from tflm_codegen.config.yaml_loader import read_yaml_text

    return read_yaml_text(text)


def config_from_dict(raw: Mapping[str, Any]) -> Config:
    """Validate plain values (nested as the YAML, e.g. from :func:`read_yaml`) into a config.

    Parameters
    ----------
    raw : mapping
        The document: ``{"name": ..., "plant": {...}, "observer": {...}, ...}``.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        A missing, unknown or invalid value (its dotted key path given).
    """
    from tflm_codegen.config.document import parse_config

    return parse_config(raw)


def design(config: Config, tuned: TuningResult | None = None) -> ObserverDesign:
    """Design the observer of ``config`` (the design that ``check`` and ``generate`` use).

    Parameters
    ----------
    config : Config
    tuned : TuningResult, optional
        A result of :func:`tune`: its K_p (``tuning.search: K_p``) or Kalman weights
        (``tuning.search: kalman``) replace the config's.

    Returns
    -------
    ObserverDesign
        Gains ``K_e``, ``K_p`` (nx,) of eq. 14 (paper's route: continuous, state/s per m;
        ``kalman``: per sample, state per m), ``error_eigenvalues`` (1/s), ``error_modes``
        ((Hz, damping ratio) pairs), ``observability``, ``spectral_radius``, the discrete
        observer ``discrete`` (``Phi``, ``Gamma_u``, ``Gamma_y``, ``C``, ``A_d``, ``B_d``
        of x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k], y = [Z, ω(L)]), the model ``model``.
        ``refusal()`` is None for a usable design, else the reason; the error bars are in
        :func:`check`'s ``error_bars``.

    Raises
    ------
    DesignError
        No gains exist (e.g. the Riccati equation has no stabilizing solution). An
        unstable or unobservable design is returned, not raised: see ``refusal()``.
    """
    from tflm_codegen.design.observer import design_observer

    if tuned is None:
        return design_observer(config)
    return design_observer(config, K_p=tuned.K_p, kalman=tuned.kalman)


def check(config: Config) -> dict[str, Any]:
    """Design, check and simulate ``config``: the report of ``tflm-codegen check --json``.

    Parameters
    ----------
    config : Config

    Returns
    -------
    dict
        JSON-ready; its keys are described in :mod:`tflm_codegen.report.design_report`
        (e.g. ``usable``, ``verdict``, ``K_e``, ``K_p``, ``error_modes``,
        ``error_bars``, ``metrics``: rms errors of ``ILO``, ``CO``, ``CO_measured`` and
        ``static`` over the scenario). A refused design is reported (``usable`` False,
        ``verdict`` the reason, ``metrics`` None), not raised; the command exits 2 on it.
    """
    from tflm_codegen.report.design_report import build_report

    return build_report(config)


def generate(config: Config, out: str | PathLike[str]) -> Path:
    """Write the firmware folder of ``config`` into ``out``, as ``tflm-codegen CONFIG -o OUT``.

    The folder is written atomically and byte-identically for the same config; files of
    ``out`` that tflm-codegen did not write are left alone (its manifest
    ``.tflm-codegen-manifest`` lists what a later run may replace).

    Parameters
    ----------
    config : Config
    out : str or path-like
        The output folder (created if missing).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    DesignError
        The design is refused (unstable or unobservable); nothing is written.
    TflmError
        An untested CasADi or cantools release, a file in the way of the output or a
        folder that cannot be written.
    """
    from tflm_codegen.emit.pipeline import generate_config

    return generate_config(config, Path(out))


def tune(config: Config, seed: int | None = None, runs: int = 1, workers: int = 1,
         scheduler: str | None = None) -> TuningResult:
    """Tune the gains of ``config`` with the MPGA, as ``tflm-codegen tune`` (without files).

    The search, box, objective, scenario set and MPGA settings are the config's
    ``tuning:`` section; the truth runs are simulated once for all seeds.

    Parameters
    ----------
    config : Config
    seed : int, optional
        First seed (default ``tuning.seed``); the runs use seed, seed + 1, ...
    runs : int, optional
        MPGA runs (default 1); the best is returned.
    workers : int, optional
        Local Dask worker processes for a scenario set (default 1: everything in this
        process, no Dask); a single scenario always runs in this process.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``) instead of local workers.

    Returns
    -------
    TuningResult
        The best run: ``J`` (m s, or dimensionless for ``aggregate: relative``),
        ``J_conventional`` (of the conventional observer), ``K_p`` or ``kalman`` (the tuned
        gains or weights; pass the result to :func:`design` as ``tuned``), ``seed``,
        ``generations``, ``history`` (best J per generation) and ``stopped_by``.

    Raises
    ------
    ConfigError
        ``runs`` or ``workers`` below 1, or a seed of the runs outside 0..2^32 - 1 (the
        range of ``tuning.seed``, so that a config can repeat any run).
    OSError
        No Dask scheduler answers at ``scheduler``.
    tflm_codegen.tuning.mpga.InfeasibleError
        No candidate in the box gives a stable observer.
    """
    from tflm_codegen.sim.executor import InProcess, open_executor
    from tflm_codegen.tuning.tune import prepare_fitness, run_seeds
    from tflm_codegen.tuning.tune import tune as _tune

    for key, value in (("runs", runs), ("workers", workers)):
        if value < 1:
            raise ConfigError(key, f"{value} is not positive", "a positive integer is allowed")
    seeds = run_seeds(config, seed, runs, "seed")
    executor = (InProcess() if config.tuning.scenarios is None
                else open_executor(scheduler, workers))
    try:
        fitness = prepare_fitness(config, executor)
        results = [_tune(config, seed=run_seed, fitness=fitness) for run_seed in seeds]
    finally:
        executor.close()
    return min(results, key=lambda r: r.J)


@dataclass(frozen=True)
class Simulation:
    """The config's scenario (paper section 4): the truth run and every estimator on it.

    Attributes
    ----------
    config : Config
    design : ObserverDesign
        The observer simulated (ILO).
    truth : Trajectory
        The FE truth plant under the scenario's position control, at samples k = 0..N-1:
        ``time`` (s), ``force`` (N), ``slider_position`` (m), ``slider_velocity`` (m/s),
        ``tip_deflection`` (m), ``deflection`` (N, n_points) at ``config.observer.points``
        (m), ``measurements`` (N, 2): [Z, ω(L)] with the sensor noise.
    estimates : dict of str to Estimates
        ``ILO`` (the design), ``CO`` (conventional observer, no tip feedback, started as
        ``scenario.observer_start``), ``CO_measured`` (the CO started at the measured
        position) and ``static`` (measured tip × φ₁(x)/φ₁(L); its slider signals are NaN),
        each with ``slider_position``, ``slider_velocity``, ``tip_deflection`` (N,) and
        ``deflection`` (N, n_points): the float64 estimates x̂[k] aligned with the truth.
    metrics : dict of str to dict
        Per estimator, the errors (truth - estimate) from ``scenario.metrics_start`` on, as
        :func:`check`'s ``metrics``: ``{slider_position, slider_velocity, tip_deflection:
        {rms, max, iae, nrms}, points: [{x, rms, max, iae, nrms}, ...]}``.
    """

    config: Config
    design: ObserverDesign
    truth: Trajectory
    estimates: dict[str, Estimates]
    metrics: dict[str, Any]

    @property
    def time(self) -> np.ndarray:
        """t_k of the samples (s), ``truth.time``."""
        return self.truth.time

    @property
    def scored(self) -> np.ndarray:
        """The rows every score uses (bool, t_k >= ``scenario.metrics_start``)."""
        from tflm_codegen.sim.scenario import scored_rows

        return scored_rows(self.time, self.config.scenario.metrics_start,
                           self.config.observer.sample_time)


def simulate(config: Config, observer: ObserverDesign | None = None) -> Simulation:
    """Run the config's scenario on the FE truth plant and every estimator on it.

    The run of :func:`check`'s ``metrics`` and of ``tflm-codegen report`` (without the
    robustness sweeps): float64 Python reference, not the generated C.

    Parameters
    ----------
    config : Config
    observer : ObserverDesign, optional
        Default :func:`design` of ``config``; e.g. ``design(config, tuned=result)``.

    Returns
    -------
    Simulation

    Raises
    ------
    DesignError
        The design is refused (unstable or unobservable).
    ConfigError
        On ``scenario.controller`` when the simulated closed loop diverges.
    """
    from tflm_codegen.model.fe_plant import FEPlant
    from tflm_codegen.report.design_report import scenario_estimates, scenario_metrics

    observer = observer if observer is not None else design(config)
    observer.require_usable()
    plant = FEPlant(config.truth_plant, config.observer.sample_time)
    truth, estimates = scenario_estimates(config, observer, plant)
    metrics = {name: scenario_metrics(config, truth, est) for name, est in estimates.items()}
    return Simulation(config=config, design=observer, truth=truth, estimates=estimates,
                      metrics=metrics)

"""The ``tuning:`` section: the MPGA search of the observer gains (paper section 3, eq. 23).

:class:`MPGASettings` are the settings of the minimizer
:func:`tflm_codegen.tuning.mpga.minimize`; :class:`TuningConfig` adds what is searched
(the box of K_p, or of the Kalman process-noise weights) and against what (objective,
aggregate, final time, and the :class:`ScenarioSetConfig` of off-nominal plants, noise
and moves the gains must work on).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np

from tflm_codegen.config.motion import KIND, MOTIONS, Motion, parse_motion
from tflm_codegen.config.observer import ObserverConfig
from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.config.scenario import ScenarioConfig
from tflm_codegen.config.section import Section, type_name
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import default_of, setting, setting_of

__all__ = ["AGGREGATES", "DEFAULT_BOUND", "DEFAULT_ERROR_LIMIT", "KALMAN_SPAN", "MAX_SEED",
           "OBJECTIVES", "SEARCHES", "Aggregate",
           "MPGASettings", "Objective", "ScenarioSetConfig", "Search", "TuningConfig",
           "parse_tuning"]

MAX_SEED = 2**32 - 1
"""The largest ``tuning.seed`` (and MPGA seed of any run)."""

Objective = Literal["tip", "points"]
"""What the tuning scores (see :class:`TuningConfig`)."""
Search = Literal["K_p", "kalman"]
"""What the tuning searches (see :class:`TuningConfig`)."""
Aggregate = Literal["mean", "worst", "relative"]
"""How the tuning combines the scenarios of a set (see :class:`TuningConfig`)."""
OBJECTIVES: tuple[Objective, ...] = get_args(Objective)
SEARCHES: tuple[Search, ...] = get_args(Search)
AGGREGATES: tuple[Aggregate, ...] = get_args(Aggregate)
DEFAULT_BOUND = 2000.0
"""Default MPGA search box of every K_p element: [-DEFAULT_BOUND, DEFAULT_BOUND] (1/s per m)."""
KALMAN_SPAN = 1000.0
"""Default box of each Kalman weight: [w / KALMAN_SPAN, w * KALMAN_SPAN] around its value."""
DEFAULT_ERROR_LIMIT = 0.07
"""Default soft limit of the normalized RMS error of the ``relative`` aggregate."""


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"MPGASettings.{name}: must be an int, got {value!r}")
    if value < minimum:
        raise ValueError(f"MPGASettings.{name}: must be >= {minimum}, got {value}")


def _check_range(name: str, value: object) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ValueError(
            f"MPGASettings.{name}: must be a pair (low, high) of numbers, got {value!r}"
        ) from None
    if not (0.0 <= low <= high <= 1.0):
        raise ValueError(f"MPGASettings.{name}: must satisfy 0 <= low <= high <= 1, got {value!r}")
    return low, high


@dataclass(frozen=True)
class MPGASettings:
    """Settings of :func:`tflm_codegen.tuning.mpga.minimize`; validated on construction.

    Attributes
    ----------
    populations : int
        Number M of populations (>= 1; immigration needs >= 2).
    individuals : int
        Individuals N per population (>= 2).
    crossover_range : tuple of float
        ``(low, high)`` in [0, 1] from which each population's crossover probability
        (per pair) is drawn uniformly.
    mutation_range : tuple of float
        ``(low, high)`` in [0, 1] from which each population's mutation probability
        (per gene) is drawn uniformly.
    stall_generations : int
        Stop after this many consecutive generations without strict improvement of the
        best-so-far value (>= 1); the paper's "retentive generations".
    max_generations : int
        Upper bound on the generations after the initial population (>= 1); also the
        horizon ``T`` of the non-uniform mutation.
    seed : int
        Seed (>= 0) of the single ``numpy.random.Generator`` behind all randomness.

    Raises
    ------
    ValueError
        A field is out of range; the message names the field.
    """

    populations: int = setting("integer", "MPGA populations M", default=10, minimum=1,
                               maximum=100)
    individuals: int = setting("integer", "individuals per population N", default=40,
                               minimum=2, maximum=1000)
    crossover_range: tuple[float, float] = setting(
        "pair", "range of each population's crossover probability (per pair)",
        default=(0.7, 0.9), minimum=0.0, maximum=1.0)
    mutation_range: tuple[float, float] = setting(
        "pair", "range of each population's mutation probability (per gene)",
        default=(0.001, 0.05), minimum=0.0, maximum=1.0)
    stall_generations: int = setting("integer", "stop after this many generations without "
                                     "improvement", default=10, minimum=1, maximum=1000)
    max_generations: int = setting("integer", "at most this many generations", default=200,
                                   minimum=1, maximum=10000)
    seed: int = setting("integer", "MPGA seed", default=0, minimum=0, maximum=MAX_SEED)

    def __post_init__(self) -> None:
        """Integers from their settings' minimum up (the YAML's maximums are the config's,
        not the minimizer's), ranges within [0, 1]."""
        for name in ("populations", "individuals", "crossover_range", "mutation_range",
                     "stall_generations", "max_generations", "seed"):
            if setting_of(MPGASettings, name).kind == "pair":
                # Normalize to tuples of float so the frozen settings stay hashable.
                object.__setattr__(self, name, _check_range(name, getattr(self, name)))
            else:
                _check_int(name, getattr(self, name),
                           int(setting_of(MPGASettings, name).minimum or 0))


def _levels(doc: str, unit: str, strict: bool) -> Any:
    """A non-empty list of levels, each a number >= 0 (> 0 when ``strict``)."""
    return setting("vector", doc, unit, minimum=0.0, strict=strict)


@dataclass(frozen=True)
class ScenarioSetConfig:
    """A set of closed-loop scenarios: the Cartesian product of its levels.

    Each scenario is the config's scenario (controller, duration, slider noise) run on a
    truth plant that differs from ``plant`` in the listed parameters; the observer and
    the controller keep the nominal ``plant``. A level list not given is the nominal value.

    Attributes
    ----------
    payload_mass : tuple of float
        m_t of the truth plant, kg.
    youngs_modulus_scale : tuple of float
        E_b of the truth plant as a multiple of ``plant.youngs_modulus`` (stiffness tolerance).
    structural_damping : tuple of float
        μ_s of the truth plant, N s/m².
    coulomb_friction : tuple of float
        Coulomb slider friction of the truth plant, N.
    tip_noise : tuple of float
        σ of the tip-deflection sensor noise, m (each scenario has its own seed).
    moves : tuple of Motion, or None
        Motions (point-to-point moves, scans, taps; :mod:`tflm_codegen.config.motion`);
        None: the scenario's own move.
    fe_elements : int
        Beam elements of the set's truth plants (a numerical setting).
    """

    payload_mass: tuple[float, ...] = _levels("levels of the truth plant's m_t", "kg", False)
    youngs_modulus_scale: tuple[float, ...] = _levels("levels of E_b as a multiple of "
                                                      "plant.youngs_modulus", "", True)
    structural_damping: tuple[float, ...] = _levels("levels of mu_s", "N s/m^2", False)
    coulomb_friction: tuple[float, ...] = _levels("levels of the Coulomb guide friction", "N",
                                                  False)
    tip_noise: tuple[float, ...] = _levels("levels of sigma of the tip-deflection sensor",
                                           "m", False)
    moves: tuple[Motion, ...] | None = setting("sections", "motions of the set", of=MOTIONS,
                                               tag=KIND)
    fe_elements: int = setting("integer", "beam elements of the set's truth plants",
                               minimum=2, maximum=200)

    @property
    def size(self) -> int:
        """Number of scenarios (the product of the level counts)."""
        return (len(self.payload_mass) * len(self.youngs_modulus_scale)
                * len(self.structural_damping) * len(self.coulomb_friction)
                * len(self.tip_noise) * (len(self.moves) if self.moves else 1))


@dataclass(frozen=True)
class TuningConfig:
    """Settings of the MPGA tuning (``tflm-codegen tune``, paper section 3, eq. 23).

    Attributes
    ----------
    lower, upper : tuple of float
        Search box: of K_p (``search: K_p``, nx values each, state order, 1/s per m of
        tip deflection), or of the Kalman weights (``search: kalman``, in the order
        force, modes..., force_drift, in their units; searched in log10); ``lower[i] <=
        upper[i]`` (equal fixes that element).
    final_time : float
        t_f of eq. 23 in s (0 < t_f <= scenario.duration; default scenario.duration).
    mpga : MPGASettings
        Populations, individuals, crossover and mutation ranges, stall and maximum
        generations and seed of :func:`tflm_codegen.tuning.mpga.minimize` (``tune --seed``
        overrides the seed).
    objective : Objective
        ``tip``: the error of ω(L) (eq. 23); ``points``: the errors at ``observer.points``.
    search : Search
        ``K_p`` (the paper's route, K_e fixed) or ``kalman`` (the process-noise weights of
        ``observer.kalman``; every candidate is stable by construction).
    scenarios : ScenarioSetConfig or None
        The scenario set; None: the config's scenario alone.
    aggregate : Aggregate
        Over the set: ``mean`` or ``worst`` of J_s = ∫ |error| dt (eq. 23 per scenario,
        m s), or ``relative`` (see :mod:`tflm_codegen.tuning.fitness`): errors relative to
        the static mode-shape estimate, geometric mean times worst, with a soft limit.
    error_limit : float
        Soft limit of the normalized RMS error of the ``relative`` aggregate.
    """

    lower: tuple[float, ...] = setting("vector", "lower ends of the search box",
                                       key="bounds.lower")
    upper: tuple[float, ...] = setting("vector", "upper ends of the search box",
                                       key="bounds.upper")
    final_time: float = setting("number", "t_f of eq. 23", "s", minimum=0.0, strict=True)
    mpga: MPGASettings = setting("inline", "the minimizer's settings",
                                 default_factory=MPGASettings, of=(MPGASettings,))
    objective: Objective = setting("choice", "what the tuning scores", default="tip",
                                   choices=OBJECTIVES, what="an objective")
    search: Search = setting("choice", "what the MPGA searches", default="K_p",
                             choices=SEARCHES, what="a search")
    scenarios: ScenarioSetConfig | None = setting("section", "the scenario set", default=None,
                                                  of=(ScenarioSetConfig,))
    aggregate: Aggregate = setting("choice", "how the set's scenarios combine",
                                   default="mean", choices=AGGREGATES, what="an aggregate")
    error_limit: float = setting("number", "soft limit of the normalized RMS error of "
                                 "relative", default=DEFAULT_ERROR_LIMIT, minimum=0.0,
                                 strict=True)


def parse_tuning(sec: Section, plant: PlantConfig, observer: ObserverConfig,
                 scenario: ScenarioConfig, nx: int) -> TuningConfig:
    """Validate ``tuning:`` (a section of :class:`TuningConfig`) for the config's arm,
    observer and scenario; ``nx`` is the observer's state dimension."""
    duration, sample_time = scenario.duration, observer.sample_time
    objective = sec.value("objective")
    search = sec.value("search", "kalman" if observer.route == "kalman" else "K_p")
    if (search == "kalman") != (observer.route == "kalman"):
        raise ConfigError(sec.path("search"), f"{search} does not fit the observer's design "
                          "route", "search: kalman with observer.kalman, search: K_p with "
                          "observer.K_e or observer.riccati is allowed")
    scenarios = _parse_scenario_set(sec.part("scenarios"), plant, scenario,
                                    sample_time) if sec.has("scenarios") else None
    aggregate = sec.value("aggregate", "relative" if scenarios and objective == "points"
                          else None)
    if aggregate == "relative" and objective != "points":
        raise ConfigError(sec.path("aggregate"), "relative needs objective: points (the "
                          "static estimate is of the points)", "objective: points with "
                          "aggregate: relative, or aggregate: mean or worst is allowed")
    error_limit = sec.value("error_limit")
    final_time = sec.value("final_time", duration)
    if not sample_time <= final_time <= duration:
        raise ConfigError(sec.path("final_time"), f"{final_time:g} s is out of range",
                          f"observer.sample_time = {sample_time:g} s <= final_time <= "
                          f"scenario.duration = {duration:g} s is allowed")
    if final_time <= scenario.metrics_start:
        raise ConfigError(sec.path("final_time"), f"{final_time:g} s ends before errors are "
                          f"scored", f"final_time > scenario.metrics_start = "
                          f"{scenario.metrics_start:g} s is allowed")
    if observer.kalman is not None:                     # search kalman (checked above)
        lower, upper = _parse_weight_bounds(sec, observer.kalman.weights)
    else:
        lower, upper = _parse_bounds(sec, nx)
    m = sec.inline("mpga")
    mpga = MPGASettings(
        populations=m.value("populations"),
        individuals=m.value("individuals"),
        crossover_range=_parse_range(m, "crossover_range"),
        mutation_range=_parse_range(m, "mutation_range"),
        stall_generations=m.value("stall_generations"),
        max_generations=m.value("max_generations"),
        seed=m.value("seed"),
    )
    return TuningConfig(lower=lower, upper=upper, final_time=final_time, mpga=mpga,
                        objective=objective, search=search, scenarios=scenarios,
                        aggregate=aggregate, error_limit=error_limit)


def _parse_scenario_set(sec: Section, plant: PlantConfig, scenario: ScenarioConfig,
                        sample_time: float) -> ScenarioSetConfig:
    def levels(key: str, nominal: float) -> tuple[float, ...]:
        values: tuple[float, ...] = sec.value(key, (nominal,))
        if not values:
            raise ConfigError(sec.path(key), "is empty", "a list of at least one level is "
                              "allowed")
        s = setting_of(ScenarioSetConfig, key)
        for i, v in enumerate(values):
            Section.as_number(v, sec.path(f"{key}[{i}]"), minimum=s.minimum, strict=s.strict)
        return values

    moves = None
    if sec.has("moves"):
        raw = sec.require("moves")
        if not isinstance(raw, list) or not raw:
            raise ConfigError(sec.path("moves"), "is not a non-empty list",
                              "a list of motions (point_to_point, scan or tap) is allowed")
        moves = tuple(parse_motion(item, sec.path(f"moves[{i}]"), scenario.duration,
                                   sample_time) for i, item in enumerate(raw))
    return ScenarioSetConfig(
        payload_mass=levels("payload_mass", plant.payload_mass),
        youngs_modulus_scale=levels("youngs_modulus_scale", 1.0),
        structural_damping=levels("structural_damping", plant.structural_damping),
        coulomb_friction=levels("coulomb_friction", plant.coulomb_friction),
        tip_noise=levels("tip_noise", scenario.noise.tip_deflection),
        moves=moves,
        fe_elements=sec.value("fe_elements", plant.fe_elements),
    )


def _parse_weight_bounds(sec: Section, weights: tuple[float, ...]
                         ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Box of the Kalman weights: ``[low, high]`` for all, or ``{lower, upper}``; > 0."""
    if not sec.has("bounds"):
        return (tuple(w / KALMAN_SPAN for w in weights),
                tuple(w * KALMAN_SPAN for w in weights))
    lower, upper = _parse_bounds(sec, len(weights))
    for i, low in enumerate(lower):
        if low <= 0.0:
            raise ConfigError(sec.path("bounds"), f"lower bound {low:g} of weight {i} is not "
                              "positive", "positive bounds (the weights are searched in "
                              "log10) are allowed")
    return lower, upper


def _parse_range(sec: Section, key: str) -> tuple[float, float]:
    """The pair ``key`` of :class:`MPGASettings`: [low, high] with lo <= low <= high <= hi,
    the ends of its setting."""
    s = setting_of(MPGASettings, key)
    lo, hi = s.minimum or 0.0, s.maximum or 1.0
    allowed = f"a list [low, high] with {lo:g} <= low <= high <= {hi:g} is allowed"
    if not sec.has(key):
        default: tuple[float, float] = default_of(MPGASettings, key)
        return default
    value = sec.require(key)
    if not isinstance(value, list) or len(value) != 2:
        what = f"has {len(value)} values" if isinstance(value, list) else \
            f"is a {type_name(value)}"
        raise ConfigError(sec.path(key), what, allowed)
    low, high = (Section.as_number(v, sec.path(f"{key}[{i}]")) for i, v in enumerate(value))
    if not lo <= low <= high <= hi:
        raise ConfigError(sec.path(key), f"[{low:g}, {high:g}] is out of range", allowed)
    return low, high


def _parse_bounds(sec: Section, nx: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``bounds: [low, high]`` for every element, or ``{lower: [nx], upper: [nx]}``."""
    path = sec.path("bounds")
    raw = sec.require("bounds") if sec.has("bounds") else [-DEFAULT_BOUND, DEFAULT_BOUND]
    if isinstance(raw, dict):
        box = sec.group("bounds")
        lower, upper = box.value("lower", length=nx), box.value("upper", length=nx)
    elif isinstance(raw, list) and len(raw) == 2:
        low, high = (Section.as_number(v, f"{path}[{i}]") for i, v in enumerate(raw))
        lower, upper = (low,) * nx, (high,) * nx
    else:
        what = f"has {len(raw)} values" if isinstance(raw, list) else f"is a {type_name(raw)}"
        raise ConfigError(path, what, f"a list [low, high] for every searched element or a "
                          f"mapping {{lower, upper}} of {nx} values each is allowed")
    for i, (low, high) in enumerate(zip(lower, upper, strict=True)):
        if low > high:
            where = f"{path}.lower[{i}]" if isinstance(raw, dict) else path
            raise ConfigError(where, f"lower {low:g} is above upper {high:g}",
                              "lower <= upper is allowed")
    return lower, upper

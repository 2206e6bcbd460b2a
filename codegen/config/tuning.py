"""The ``tuning:`` section: the MPGA search of K_p (paper section 3, eq. 23).

:class:`MPGASettings` are the settings of the minimizer
:func:`tflm_codegen.tuning.mpga.minimize`; :class:`TuningConfig` adds what is searched
(the box of K_p) and against what (objective, final time).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tflm_codegen.config.section import Section, type_name
from tflm_codegen.errors import ConfigError

__all__ = ["DEFAULT_BOUND", "OBJECTIVES", "TUNING_KEYS", "MPGASettings", "TuningConfig",
           "parse_tuning"]

OBJECTIVES = ("tip", "points")
DEFAULT_BOUND = 2000.0
"""Default MPGA search box of every K_p element: [-DEFAULT_BOUND, DEFAULT_BOUND] (1/s per m)."""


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

    populations: int = 10
    individuals: int = 40
    crossover_range: tuple[float, float] = (0.7, 0.9)
    mutation_range: tuple[float, float] = (0.001, 0.05)
    stall_generations: int = 10
    max_generations: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        _check_int("populations", self.populations, 1)
        _check_int("individuals", self.individuals, 2)
        # Normalize to tuples of float so the frozen settings stay hashable.
        object.__setattr__(
            self, "crossover_range", _check_range("crossover_range", self.crossover_range)
        )
        object.__setattr__(
            self, "mutation_range", _check_range("mutation_range", self.mutation_range)
        )
        _check_int("stall_generations", self.stall_generations, 1)
        _check_int("max_generations", self.max_generations, 1)
        _check_int("seed", self.seed, 0)


@dataclass(frozen=True)
class TuningConfig:
    """Settings of the MPGA tuning of K_p (``tflm-codegen tune``, paper section 3, eq. 23).

    Attributes
    ----------
    lower, upper : tuple of float
        Search box of K_p, 2n+2 values each (state order, 1/s per m of tip deflection);
        ``lower[i] <= upper[i]`` (equal fixes that element).
    final_time : float
        t_f of eq. 23 in s (0 < t_f <= scenario.duration; default scenario.duration).
    mpga : MPGASettings
        Populations, individuals, crossover and mutation ranges, stall and maximum
        generations and seed of :func:`tflm_codegen.tuning.mpga.minimize` (``tune --seed`` overrides
        the seed).
    objective : str
        ``tip``: J = ∫ |w̃(L, t)| dt (eq. 23); ``points``: J = ∫ Σ_l |w̃(x_l, t)| dt over
        ``observer.points``; in m s, against the FE truth plant.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    final_time: float
    mpga: MPGASettings = field(default_factory=MPGASettings)
    objective: str = "tip"


TUNING_KEYS = {"populations", "individuals", "crossover_range", "mutation_range", "bounds",
                "stall_generations", "max_generations", "seed", "objective", "final_time"}


def parse_tuning(sec: Section, nx: int, duration: float, sample_time: float) -> TuningConfig:
    d = TuningConfig(lower=(), upper=(), final_time=duration)
    objective = sec.string("objective", d.objective)
    if objective not in OBJECTIVES:
        raise ConfigError(sec.path("objective"), f"{objective!r} is not an objective",
                          " or ".join(OBJECTIVES) + " is allowed")
    final_time = sec.number("final_time", duration, minimum=0.0, strict=True)
    if not sample_time <= final_time <= duration:
        raise ConfigError(sec.path("final_time"), f"{final_time:g} s is out of range",
                          f"observer.sample_time = {sample_time:g} s <= final_time <= "
                          f"scenario.duration = {duration:g} s is allowed")
    lower, upper = _parse_bounds(sec, nx)
    m = d.mpga
    mpga = MPGASettings(
        populations=sec.integer("populations", m.populations, 1, 100),
        individuals=sec.integer("individuals", m.individuals, 2, 1000),
        crossover_range=_parse_range(sec, "crossover_range", m.crossover_range, 0.0, 1.0),
        mutation_range=_parse_range(sec, "mutation_range", m.mutation_range, 0.0, 1.0),
        stall_generations=sec.integer("stall_generations", m.stall_generations, 1, 1000),
        max_generations=sec.integer("max_generations", m.max_generations, 1, 10000),
        seed=sec.integer("seed", m.seed, 0, 2**32 - 1),
    )
    return TuningConfig(lower=lower, upper=upper, final_time=final_time, mpga=mpga,
                        objective=objective)


def _parse_range(sec: Section, key: str, default: tuple[float, float], lo: float,
                 hi: float) -> tuple[float, float]:
    """A pair [low, high] with lo <= low <= high <= hi."""
    allowed = f"a list [low, high] with {lo:g} <= low <= high <= {hi:g} is allowed"
    if not sec.has(key):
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
        box = sec.section("bounds", {"lower", "upper"})
        lower, upper = box.vector("lower", None, length=nx), box.vector("upper", None, length=nx)
    elif isinstance(raw, list) and len(raw) == 2:
        low, high = (Section.as_number(v, f"{path}[{i}]") for i, v in enumerate(raw))
        lower, upper = (low,) * nx, (high,) * nx
    else:
        what = f"has {len(raw)} values" if isinstance(raw, list) else f"is a {type_name(raw)}"
        raise ConfigError(path, what, f"a list [low, high] for every K_p element or a mapping "
                          f"{{lower, upper}} of {nx} values each is allowed")
    for i, (low, high) in enumerate(zip(lower, upper, strict=True)):
        if low > high:
            where = f"{path}.lower[{i}]" if isinstance(raw, dict) else path
            raise ConfigError(where, f"lower {low:g} is above upper {high:g}",
                              "lower <= upper is allowed")
    return lower, upper

"""The ``observer:`` section: sample time, estimated points and the gains of eq. 14.

Two design routes give the gains (exactly one of ``K_e``, ``riccati`` and ``kalman``):

* the paper's (section 3): K_e explicit or from the Riccati equation eq. 16–17, K_p
  explicit or tuned by the MPGA;
* ``kalman``: the steady-state discrete Kalman filter of the two-measurement system
  y = [Z, ω(L)] with the sensor noise ``noise`` and the process noise of ``kalman``
  (:mod:`tflm_codegen.design.kalman`); its two gain columns are K_e and K_p of eq. 14.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tflm_codegen.config.plant import ModelConfig, PlantConfig
from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import setting, setting_of

__all__ = ["MAX_SCHEDULE_SPEED", "MIN_SCHEDULE_SPAN", "WEIGHT_MAX", "GainSchedule",
           "KalmanConfig", "ObserverConfig", "RiccatiConfig", "Route", "SensorNoise",
           "parse_observer", "parse_riccati"]

Route = Literal["paper", "kalman"]
"""The design routes of the gains (module doc): ``paper`` (explicit or Riccati K_e, with
K_p) or ``kalman``."""

WEIGHT_MAX = 1e30
"""Largest noise σ, of a process-noise weight or a sensor: its square stays far from
overflow."""


def _sigma(doc: str, unit: str) -> Any:
    """A noise σ: a number 0 < σ <= :data:`WEIGHT_MAX`, required."""
    return setting("number", doc, unit, minimum=0.0, strict=True, maximum=WEIGHT_MAX)


@dataclass(frozen=True)
class RiccatiConfig:
    """Weights of the observer Riccati equation (paper eq. 17).

    ``Q`` is the (2n+2, 2n+2) symmetric positive definite state weight, ``R`` the positive
    weight of the slider-position measurement.
    """

    Q: tuple[tuple[float, ...], ...] = setting("matrix", "state weight of eq. 17")
    R: float = setting("number", "weight of the slider-position measurement of eq. 17")


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations (m) of one sample of the slider-position and tip-deflection sensors."""

    slider_position: float = _sigma("sigma of one slider-position sample", "m")
    tip_deflection: float = _sigma("sigma of one tip-deflection sample", "m")


@dataclass(frozen=True)
class KalmanConfig:
    """Process noise of the Kalman design: white-noise densities the model lacks.

    Attributes
    ----------
    force : float
        σ_F of a white force on the slider, N/√Hz (N s^1/2).
    modes : tuple of float
        Per mode i: σ_i of a white acceleration of the tip deflection in that mode
        (φ_i(L) q̈_i), m s^-2/√Hz (m s^-3/2); it stands for what the mode's model lacks.
    force_drift : float or None
        σ_d of the random walk of the force disturbance d, N s^-1/√Hz (N s^-1/2);
        set exactly when ``model.force_disturbance`` is.
    tip_bias_drift : float or None
        σ_b of the random walk of the tip-sensor bias b, m s^-1/√Hz (m s^-1/2); set
        exactly when ``model.tip_bias`` is.
    """

    force: float = _sigma("sigma of a white force on the slider", "N/√Hz")
    modes: tuple[float, ...] = setting("vector", "per mode: sigma of a white acceleration of "
                                       "the tip deflection", "m s^-2/√Hz",
                                       minimum=0.0, strict=True, maximum=WEIGHT_MAX)
    force_drift: float | None = _sigma("sigma of the random walk of the force disturbance",
                                       "N/s/√Hz")
    tip_bias_drift: float | None = setting("number", "sigma of the random walk of the "
                                           "tip-sensor bias", "m/s/√Hz", default=None,
                                           minimum=0.0, strict=True, maximum=WEIGHT_MAX)

    @property
    def weights(self) -> tuple[float, ...]:
        """The weights in search order: force, modes..., force_drift, tip_bias_drift (those
        set)."""
        extra = tuple(w for w in (self.force_drift, self.tip_bias_drift) if w is not None)
        return (self.force, *self.modes, *extra)

    def with_weights(self, weights: tuple[float, ...]) -> KalmanConfig:
        """The same structure with new weights (order of :attr:`weights`)."""
        n = len(self.modes)
        rest = iter(weights[1 + n:])
        drift = None if self.force_drift is None else next(rest)
        bias = None if self.tip_bias_drift is None else next(rest)
        return KalmanConfig(force=weights[0], modes=tuple(weights[1:1 + n]),
                            force_drift=drift, tip_bias_drift=bias)


MAX_SCHEDULE_SPEED = 100.0
"""Largest ``observer.schedule.speeds`` end, m/s (far above any linear guide's speed)."""

MIN_SCHEDULE_SPAN = 1e-6
"""Smallest v_moving − v_slow of ``observer.schedule.speeds``, m/s: the blend's slope
1 / span (s/m) stays a float32 the C can hold, and a narrower band is a switch."""


@dataclass(frozen=True)
class GainSchedule:
    """A second Kalman gain for a slow slider, blended with ``observer.kalman``'s.

    Every sample the gain is L = (1 − β) L_moving + β L_slow, where β, the weight of the
    slow gain, follows the estimated slider speed v = |dẐ/dt| before the step: 1 at
    v <= ``speeds[0]``, 0 at v >= ``speeds[1]``, linear in between
    (:mod:`tflm_codegen.design.schedule`).

    Attributes
    ----------
    slow : KalmanConfig
        The process noise of the gain at and below ``speeds[0]`` (same structure as
        ``observer.kalman``): a slider that sticks, reverses or holds while the beam rings.
    speeds : tuple of float
        (v_slow, v_moving), m/s, 0 <= v_slow, v_slow + :data:`MIN_SCHEDULE_SPAN` <= v_moving
        <= :data:`MAX_SCHEDULE_SPEED`.
    """

    slow: KalmanConfig = setting("section", "the Kalman weights at and below speeds[0]",
                                 of=(KalmanConfig,))
    speeds: tuple[float, float] = setting("pair", "estimated slider speeds |dZ/dt| at and "
                                          "below which the slow gain holds, and at and above "
                                          "which observer.kalman's (linear in between)",
                                          "m/s", minimum=0.0, maximum=MAX_SCHEDULE_SPEED)


@dataclass(frozen=True)
class ObserverConfig:
    """Observer settings.

    Exactly one of ``K_e`` (explicit gain, nx values), ``riccati`` and ``kalman`` is set.
    ``K_p`` is the tip-feedback gain of eq. 14 of the paper's route (all zeros:
    conventional observer); the Kalman route computes both. ``points`` are the x_l in m
    where the deflection is estimated; ``noise`` the sensor specs (required by ``kalman``).
    """

    sample_time: float = setting("number", "sample time T (at most 0.1 s)", "s", minimum=0.0,
                                 strict=True)
    points: tuple[float, ...] = setting("vector", "x_l where the deflection is estimated",
                                        "m")
    K_e: tuple[float, ...] | None = setting("vector", "explicit gain K_e, state order")
    riccati: RiccatiConfig | None = setting("section", "K_e from the Riccati equation",
                                            of=(RiccatiConfig,))
    K_p: tuple[float, ...] = setting("vector", "tip-feedback gain K_p, state order")
    kalman: KalmanConfig | None = setting("section", "the Kalman route's process noise",
                                          default=None, of=(KalmanConfig,))
    noise: SensorNoise | None = setting("section", "the sensor noise", default=None,
                                        of=(SensorNoise,))
    schedule: GainSchedule | None = setting("section", "a second Kalman gain for a slow "
                                            "slider (kalman route only)", default=None,
                                            of=(GainSchedule,))

    @property
    def route(self) -> Route:
        """``kalman`` or ``paper`` (explicit or Riccati K_e with K_p)."""
        return "kalman" if self.kalman is not None else "paper"


def parse_observer(sec: Section, plant: PlantConfig, model: ModelConfig) -> ObserverConfig:
    """Validate ``observer:`` (a section of :class:`ObserverConfig`) for the arm ``plant``
    and the model ``model``."""
    nx = model.state_dim
    sample_time = sec.value("sample_time")
    if sample_time > 0.1:
        raise ConfigError(sec.path("sample_time"), f"{sample_time} s is too long for a vibration "
                          "observer", "0 < sample_time <= 0.1 s is allowed")
    points = sec.value("points")
    if not points:
        raise ConfigError(sec.path("points"), "is empty", "1 to 16 positions in m are allowed")
    if len(points) > 16:
        raise ConfigError(sec.path("points"), f"has {len(points)} entries",
                          "1 to 16 positions in m are allowed")
    for i, x in enumerate(points):
        if not 0.0 < x <= plant.length:
            what = ("is the clamp, where the deflection is 0 by construction" if x == 0.0
                    else "is outside the beam")
            raise ConfigError(sec.path(f"points[{i}]"), f"{x} m {what}",
                              f"0 < x_l <= plant.length = {plant.length} m is allowed")
    routes = [key for key in ("K_e", "riccati", "kalman") if sec.has(key)]
    if len(routes) != 1:
        raise ConfigError(sec.path(routes[1] if routes else "K_e"),
                          " and ".join(routes) + " given" if routes
                          else "none of K_e, riccati and kalman given",
                          f"exactly one of K_e ({nx} values), riccati {{Q, R}} and kalman "
                          "{force, modes, force_drift} is allowed")
    if model.tip_bias and routes != ["kalman"]:
        raise ConfigError("model.tip_bias", f"is true with observer.{routes[0]}",
                          "a tip-sensor bias state with observer.kalman only (the paper's "
                          "gains do not estimate it) is allowed")
    noise = _parse_noise(sec.part("noise")) if sec.has("noise") else None
    kalman = None
    if routes == ["kalman"]:
        if sec.has("K_p"):
            raise ConfigError(sec.path("K_p"), "is given with kalman",
                              "K_p from the Kalman design (leave K_p out) is allowed")
        if noise is None:
            raise ConfigError(sec.path("noise"), "is missing",
                              "the sensor noise {slider_position, tip_deflection} is required "
                              "by kalman")
        kalman = _parse_kalman(sec.part("kalman"), model)
    schedule = None
    if sec.has("schedule"):
        if kalman is None:
            raise ConfigError(sec.path("schedule"), f"is given with {routes[0]}",
                              "a gain schedule with kalman only (it blends two Kalman "
                              "gains) is allowed")
        schedule = _parse_schedule(sec.part("schedule"), model)
    K_e = sec.value("K_e", length=nx) if routes == ["K_e"] else None
    riccati = parse_riccati(sec.part("riccati"), nx) if routes == ["riccati"] else None
    K_p = sec.value("K_p", (0.0,) * nx, length=nx)
    return ObserverConfig(sample_time=sample_time, points=points, K_e=K_e, riccati=riccati,
                          K_p=K_p, kalman=kalman, noise=noise, schedule=schedule)


def _parse_noise(sec: Section) -> SensorNoise:
    return SensorNoise(slider_position=sec.value("slider_position"),
                       tip_deflection=sec.value("tip_deflection"))


def _parse_kalman(sec: Section, model: ModelConfig) -> KalmanConfig:
    modes = sec.value("modes", length=model.modes)
    bounds = setting_of(KalmanConfig, "modes")
    low, high = bounds.minimum or 0.0, bounds.maximum or WEIGHT_MAX
    for i, value in enumerate(modes):
        if not low < value <= high:
            raise ConfigError(sec.path(f"modes[{i}]"), f"{value:g} is out of range",
                              f"a number {low:g} < x <= {high:g} (m s^-3/2) is allowed")
    return KalmanConfig(force=sec.value("force"), modes=modes,
                        force_drift=_state_weight(sec, "force_drift", "force_disturbance",
                                                  model.force_disturbance),
                        tip_bias_drift=_state_weight(sec, "tip_bias_drift", "tip_bias",
                                                     model.tip_bias))


def _state_weight(sec: Section, key: str, state: str, present: bool) -> float | None:
    """The weight ``key`` of the optional state ``model.<state>``: given exactly when the
    state is ``present``."""
    if sec.has(key) != present:
        raise ConfigError(sec.path(key),
                          f"is given without model.{state}" if sec.has(key)
                          else f"is missing although model.{state} is true",
                          f"{key} exactly when model.{state} is true is allowed")
    return sec.value(key) if present else None


def _parse_schedule(sec: Section, model: ModelConfig) -> GainSchedule:
    slow = _parse_kalman(sec.part("slow"), model)
    path = sec.path("speeds")
    raw = sec.require("speeds")
    allowed = (f"[v_slow, v_moving] in m/s with 0 <= v_slow, v_slow + {MIN_SCHEDULE_SPAN:g} "
               f"<= v_moving <= {MAX_SCHEDULE_SPEED:g} is allowed")
    if not isinstance(raw, list) or len(raw) != 2:
        raise ConfigError(path, "is not a list of two numbers", allowed)
    speeds = Section.as_vector(raw, path, 2)
    if not (0.0 <= speeds[0] and speeds[0] + MIN_SCHEDULE_SPAN <= speeds[1]
            <= MAX_SCHEDULE_SPEED):
        raise ConfigError(path, f"[{speeds[0]:g}, {speeds[1]:g}] is out of range", allowed)
    return GainSchedule(slow=slow, speeds=(float(speeds[0]), float(speeds[1])))


def parse_riccati(sec: Section, nx: int) -> RiccatiConfig:
    path = sec.path("Q")
    q_raw = sec.require("Q")
    if isinstance(q_raw, list) and q_raw and all(isinstance(r, list) for r in q_raw):
        rows = tuple(Section.as_vector(r, f"{path}[{i}]", nx) for i, r in enumerate(q_raw))
        if len(rows) != nx:
            raise ConfigError(path, f"has {len(rows)} rows",
                              f"a {nx}x{nx} matrix or {nx} diagonal values is allowed")
        Q = np.array(rows)
        if not np.allclose(Q, Q.T, rtol=1e-12, atol=0.0):
            raise ConfigError(path, "is not symmetric", "a symmetric positive definite matrix "
                              "is allowed")
    else:
        Q = np.diag(Section.as_vector(q_raw, path, nx))
    if np.linalg.eigvalsh(Q).min() <= 0.0:
        raise ConfigError(path, f"is not positive definite (smallest eigenvalue "
                          f"{np.linalg.eigvalsh(Q).min():.6g})",
                          "a positive definite weight (all diagonal values > 0) is allowed")
    R = sec.value("R")
    if R <= 0.0:
        raise ConfigError(sec.path("R"), f"{R} is not positive definite",
                          "a scalar R > 0 is allowed")
    return RiccatiConfig(Q=tuple(tuple(float(v) for v in row) for row in Q), R=R)

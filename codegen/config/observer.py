"""The ``observer:`` section: sample time, estimated points and the gains of eq. 14."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tflm_codegen.config.plant import ModelConfig, PlantConfig
from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError

__all__ = ["ObserverConfig", "RiccatiConfig", "parse_observer", "parse_riccati"]


@dataclass(frozen=True)
class RiccatiConfig:
    """Weights of the observer Riccati equation (paper eq. 17).

    ``Q`` is the (2n+2, 2n+2) symmetric positive definite state weight, ``R`` the positive
    weight of the slider-position measurement.
    """

    Q: tuple[tuple[float, ...], ...]
    R: float


@dataclass(frozen=True)
class ObserverConfig:
    """Observer settings.

    Exactly one of ``K_e`` (explicit gain, 2n+2 values) and ``riccati`` is set.
    ``K_p`` is the tip-feedback gain of eq. 14 (all zeros: conventional observer).
    ``points`` are the x_l in m where the deflection is estimated.
    """

    sample_time: float
    points: tuple[float, ...]
    K_e: tuple[float, ...] | None
    riccati: RiccatiConfig | None
    K_p: tuple[float, ...]


def parse_observer(sec: Section, plant: PlantConfig, model: ModelConfig) -> ObserverConfig:
    nx = 2 * model.modes + 2
    sample_time = sec.number("sample_time", None, minimum=0.0, strict=True)
    if sample_time > 0.1:
        raise ConfigError(sec.path("sample_time"), f"{sample_time} s is too long for a vibration "
                          "observer", "0 < sample_time <= 0.1 s is allowed")
    points = sec.vector("points", None)
    if not points:
        raise ConfigError(sec.path("points"), "is empty", "1 to 16 positions in m are allowed")
    if len(points) > 16:
        raise ConfigError(sec.path("points"), f"has {len(points)} entries",
                          "1 to 16 positions in m are allowed")
    for i, x in enumerate(points):
        if not 0.0 <= x <= plant.length:
            raise ConfigError(sec.path(f"points[{i}]"), f"{x} m is outside the beam",
                              f"0 <= x_l <= plant.length = {plant.length} m is allowed")
    has_ke, has_riccati = sec.has("K_e"), sec.has("riccati")
    if has_ke == has_riccati:
        raise ConfigError(sec.path("K_e"), "both K_e and riccati given" if has_ke
                          else "neither K_e nor riccati given",
                          "exactly one of K_e (2*modes+2 values) and riccati {Q, R} is allowed")
    K_e = sec.vector("K_e", None, length=nx) if has_ke else None
    riccati = parse_riccati(sec.section("riccati", {"Q", "R"}), nx) if has_riccati else None
    K_p = sec.vector("K_p", (0.0,) * nx, length=nx)
    return ObserverConfig(sample_time=sample_time, points=points, K_e=K_e, riccati=riccati,
                          K_p=K_p)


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
    R = sec.number("R", None)
    if R <= 0.0:
        raise ConfigError(sec.path("R"), f"{R} is not positive definite",
                          "a scalar R > 0 is allowed")
    return RiccatiConfig(Q=tuple(tuple(float(v) for v in row) for row in Q), R=R)

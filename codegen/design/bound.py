r"""A bound on every state and estimate for unlimited operation (MISRA C:2012 Dir 4.1).

The discrete observer x̂[k+1] = Φ x̂[k] + Γ w[k], Γ = [Γ_u Γ_y], w = (u, Z, ω(L)), is
driven only by inputs the application has range-checked against the DBC, |w_j| <= w̄_j,
from x̂[0] = (z_0, 0, ..., 0) with |z_0| <= z̄ (power-on or a reset at ResetPosition).
Then for every k, state i and estimate r = (H x̂)_r,

    |x̂_i[k]| <= Σ_{m>=0} (|Φ^m Γ| w̄)_i + sup_m |(Φ^m e_0)_i| z̄ =: b_i,
    |(H x̂[k])_r| <= Σ_{m>=0} (|H Φ^m Γ| w̄)_r + sup_m |(H Φ^m e_0)_r| z̄,

and each sum is attained by some input sequence at the range edges (the sign of the
impulse response), so the bound is the smallest of its kind. :func:`operation_bound`
sums the first N terms explicitly (float64; a relative 1e-6 is added for its rounding)
and bounds the tail in the modal coordinates of Φ = V Λ V⁻¹, the norm ‖V⁻¹ v‖ in which Φ
contracts by its spectral radius ρ < 1, mode by mode:

    Σ_{m>=N} |c Φ^m v| <= Σ_k |(c V)_k| |(V⁻¹ Φ^N v)_k| / (1 − |λ_k|)

for every row c of I or H and every column v of Γ (times w̄_j); the initial-state peak
beyond N is bounded by Σ_k |(c V)_k| |(V⁻¹ Φ^N e_0)_k| z̄. N grows until the tail is below
1e-6 of the bound (at most 50,000 terms; any N gives a valid bound, the report states the
tail fraction). The float32 rounding of the C step adds at most the L1 error bound of
:mod:`tflm_codegen.firmware_sim.toolchain.float_error` on top (tested).

A gain-scheduled observer (``observer.schedule``) is not time-invariant: its bound comes
from the common Lyapunov function of its two gains
(:func:`tflm_codegen.design.schedule.blend_state_bound`), valid for every blend sequence
and larger than the exact bound of either gain alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tflm_codegen.can.layout import frame_layout
from tflm_codegen.config.document import Config
from tflm_codegen.design.discretize import DiscreteObserver
from tflm_codegen.design.observer import ObserverDesign
from tflm_codegen.design.schedule import blend_state_bound
from tflm_codegen.errors import DesignError

__all__ = ["OperationBound", "design_bound", "estimate_names", "input_bounds",
           "operation_bound", "output_map", "scheduled_bound"]

_TAIL_TOLERANCE = 1e-6
_MAX_MODE_CONDITION = 1e8
_SUM_SLACK = 1e-6
"""Relative margin on the explicit sum, far above its float64 rounding (N ε ~ 1e-12)."""
_MAX_TERMS = 50_000


def output_map(design: ObserverDesign, points: tuple[float, ...]) -> np.ndarray:
    """H (3 + n_points, nx): rows Ẑ, dẐ/dt, ω̂(L), ω̂(x_l) of the C estimate."""
    model = design.model
    return np.vstack((model.slider_row, model.velocity_row, model.tip_row,
                      model.deflection_rows(points)))


@dataclass(frozen=True)
class OperationBound:
    """Componentwise bounds for unlimited operation.

    Attributes
    ----------
    inputs : ndarray (3,)
        w̄: |force| (N), |Z| (m), |ω(L)| (m), from the DBC ranges.
    initial : float
        z̄: |slider position| the observer is (re)started at, m.
    state : ndarray (nx,)
        b: bound on |x̂_i[k]| for all k (SI, state order).
    estimate : ndarray (3 + n_points,)
        Bound on |Ẑ|, |dẐ/dt|, |ω̂(L)|, |ω̂(x_l)| for all k.
    terms : int
        N, terms summed explicitly.
    contraction : float
        ρ = max |λ_k| < 1, the contraction of the modal norm of the tail bound.
    tail : float
        Largest tail added, relative to its bound.
    method : str
        How the bound was found (report.json's ``method``).
    """

    inputs: np.ndarray
    initial: float
    state: np.ndarray
    estimate: np.ndarray
    terms: int
    contraction: float
    tail: float
    method: str = ("l-infinity: explicit sum of |Phi^m Gamma| w plus a modal tail bound "
                   "(tflm_codegen.design.bound)")

    def report(self, names: tuple[str, ...]) -> dict[str, object]:
        """The ``bound`` entry of report.json (``names``: :func:`estimate_names`)."""
        return {"method": self.method,
                "inputs": {"force_N": float(self.inputs[0]),
                           "slider_position_m": float(self.inputs[1]),
                           "tip_deflection_m": float(self.inputs[2]),
                           "initial_slider_position_m": self.initial},
                "state": self.state.tolist(),
                "estimate": dict(zip(names, self.estimate.tolist(), strict=True)),
                "terms": self.terms, "contraction": self.contraction, "tail": self.tail}


def input_bounds(config: Config) -> tuple[np.ndarray, float]:
    """w̄ (force, Z, ω(L)) and z̄ from the DBC layout of the config's CAN map."""
    layout = frame_layout(config.can, config.observer.points, config.observer.sample_time)
    ranges = {s.name: max(abs(s.minimum), abs(s.maximum)) for frame in layout
              if frame.role in ("sensor", "force", "command") for s in frame.signals}
    return (np.array([ranges["Force"], ranges["SliderPosition"], ranges["TipDeflection"]]),
            float(ranges["ResetPosition"]))


def _modes(Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ = V diag(λ) V⁻¹; a :class:`DesignError` when V is too ill-conditioned for the tail
    bound (or Φ is not stable)."""
    lam, V = np.linalg.eig(Phi)
    if np.linalg.cond(V) > _MAX_MODE_CONDITION or np.max(np.abs(lam)) >= 1.0:
        raise DesignError("the observer's error dynamics Phi are not stable or have no "
                          f"well-conditioned modal basis (cond(V) > {_MAX_MODE_CONDITION:g}), "
                          "so no bound on its states for unlimited operation (MISRA C Dir "
                          "4.1) can be given; other gains or observer.kalman weights are "
                          "required")
    return lam, V, np.linalg.inv(V)


def operation_bound(discrete: DiscreteObserver, H: np.ndarray, inputs: np.ndarray,
                    initial: float) -> OperationBound:
    """Bound every state and estimate of ``discrete`` for all time (see module doc).

    Parameters
    ----------
    discrete : DiscreteObserver
        Φ, Γ_u, Γ_y of the emitted observer (predictor form).
    H : ndarray (n_out, nx)
        Output map of the estimate.
    inputs : ndarray (3,)
        w̄ = (|force|, |Z|, |ω(L)|) bounds.
    initial : float
        z̄, bound on the initial slider position (other states start at 0).

    Returns
    -------
    OperationBound
    """
    Phi = np.asarray(discrete.Phi, dtype=float)
    nx = Phi.shape[0]
    drive = np.column_stack((discrete.Gamma_u, discrete.Gamma_y)) * np.asarray(inputs)[None, :]
    start = np.zeros(nx)
    start[0] = initial
    lam, V, V_inv = _modes(Phi)
    rows = np.vstack((np.eye(nx), H))                # states, then estimates
    weights = np.abs(rows @ V)                       # |c V_k|
    decay = np.abs(lam)
    block = np.column_stack((drive, start))          # columns: forced, initial
    total = np.zeros(rows.shape[0])
    peak = np.zeros(rows.shape[0])
    terms = 0
    while True:
        image = rows @ block
        total += np.abs(image[:, :-1]).sum(axis=1)
        peak = np.maximum(peak, np.abs(image[:, -1]))
        block = Phi @ block
        terms += 1
        modal = np.abs(V_inv @ block)                # |V⁻¹ Φ^N v|, per mode and column
        tail = (weights @ (modal[:, :-1].sum(axis=1) / (1.0 - decay))
                + weights @ modal[:, -1])
        if np.all(tail <= _TAIL_TOLERANCE * (total + peak)) or terms >= _MAX_TERMS:
            break
    bound = (total + peak) * (1 + _SUM_SLACK) + tail
    return OperationBound(inputs=np.asarray(inputs, dtype=float), initial=float(initial),
                          state=bound[:nx], estimate=bound[nx:], terms=terms,
                          contraction=float(np.max(decay)),
                          tail=float(np.max(tail / (total + peak))))


def estimate_names(points: tuple[float, ...]) -> tuple[str, ...]:
    """Names of the estimate rows of :func:`output_map` in the report."""
    return ("slider_position", "slider_velocity", "tip_deflection",
            *(f"w({x:g} m)" for x in points))


def design_bound(config: Config, design: ObserverDesign) -> OperationBound:
    """:func:`operation_bound` of a usable design with the DBC input ranges of ``config``
    (a gain-scheduled design: :func:`scheduled_bound`)."""
    inputs, initial = input_bounds(config)
    H = output_map(design, config.observer.points)
    if design.slow is not None:
        return scheduled_bound(design, H, inputs, initial)
    return operation_bound(design.discrete, H, inputs, initial)


def scheduled_bound(design: ObserverDesign, H: np.ndarray, inputs: np.ndarray,
                    initial: float) -> OperationBound:
    """The bound of a usable gain-scheduled design from its certificate (module doc); the
    ``contraction`` is the certificate's c, ``terms`` 0 and ``tail`` 0 (no series)."""
    certificate = design.certificate
    assert design.slow is not None and certificate is not None and certificate.certified, \
        "a usable gain-scheduled design"
    drives = [np.column_stack((d.discrete.Gamma_u, d.discrete.Gamma_y))
              for d in (design, design.slow)]
    nx = design.model.state_dim
    bound = blend_state_bound(certificate, drives, inputs, initial,
                              rows=np.vstack((np.eye(nx), H)))
    return OperationBound(inputs=np.asarray(inputs, dtype=float), initial=float(initial),
                          state=bound[:nx], estimate=bound[nx:], terms=0,
                          contraction=certificate.contraction, tail=0.0,
                          method="P-norm: a common Lyapunov function of both gains of the "
                                 "schedule bounds every blend (tflm_codegen.design.schedule)")

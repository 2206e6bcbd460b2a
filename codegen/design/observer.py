r"""Observer design of paper section 3 (eq. 14–22), generalized to n modes.

Correction exactly as eq. 14:

.. math:: \dot{\hat x} = A\hat x + Bu + K_e(Z - \hat Z) + K_p(\omega(L) - \hat\omega(L)),
          \qquad \omega(L) = \sum_i \phi_i(L) q_i,

i.e. the gain L_o = [K_e, K_p] acts on the measurement y = [Z, ω(L)] through
C = [C_1; C_tip] and the error x̃ = x - x̂ obeys dx̃/dt = (A - K_e C_1 - K_p C_tip) x̃ (eq. 15).

* K_e either comes from the config or from the Riccati equation eq. 17 with the
  slider-position row C_1, K_e = (R^-1 C_1 P)^T (eq. 16): the Kalman-filter Riccati
  equation that python-control's ``lqe`` solves with G = I (the tests check they agree).
  It is solved with ``scipy.linalg.solve_continuous_are`` on the dual pair directly,
  because importing python-control (it loads scipy.signal) takes ~2.1 s against ~0.5 s
  for numpy and scipy.linalg, a large part of the 3 s budget of ``tflm-codegen check``;
  python-control is a test requirement only.
* The Lyapunov matrix P of eq. 18 is that Riccati solution; with an explicit K_e it is the
  solution of (A - K_e C_1) P + P (A - K_e C_1)^T + I = 0, which exists (P > 0) only when
  A - K_e C_1 is Hurwitz; otherwise there is no P and eq. 22 is not evaluated.
* Eq. 22 is evaluated, not assumed: the smallest eigenvalue of
  S = K_p C_tip P + (K_p C_tip P)^T is reported. S has rank <= 2 with eigenvalues
  c ± |K_p||P C_tip^T| (c = C_tip P K_p), so for any K_p != 0 it is indefinite unless
  K_p ∥ P C_tip^T: eq. 22 is a sufficient condition that almost no useful K_p meets.
  Stability is therefore decided by the eigenvalues of the discrete observer, which is
  what runs on the target.

The ``kalman`` route (:mod:`.kalman`) computes both columns as the steady-state discrete
Kalman gain of y = [Z, ω(L)]; its error eigenvalues are reported as their continuous
equivalents ln(z)/T and its Lyapunov figure is the discrete decrease of V = x̃ᵀP⁻¹x̃.

A gain schedule (``observer.schedule``, kalman route) adds the design of its slow weights,
``slow``, and blends the two gains every sample (:class:`.discretize.GainBlend`). Each gain
being stable is not enough for a gain that changes every sample: the design is usable
only with a certificate, a common quadratic Lyapunov function of both error dynamics
(:func:`.schedule.common_lyapunov`); without one it is refused.

Error modes: each error eigenvalue s (1/s) is also given as a frequency |s|/2π (Hz) and a
damping ratio ζ = −Re s/|s|; a design with an error mode below :data:`UNDAMPED_RATIO`
corrects that mode so slowly that its estimate rings (``check`` warns).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from tflm_codegen.config.document import Config
from tflm_codegen.config.observer import KalmanConfig, Route
from tflm_codegen.design.discretize import DiscreteObserver, GainBlend, discretize_observer
from tflm_codegen.design.kalman import kalman_gain, lyapunov_decrease
from tflm_codegen.design.schedule import BlendCertificate, common_lyapunov
from tflm_codegen.errors import DesignError
from tflm_codegen.model.modal import ModalModel, build_model

__all__ = [
    "RICCATI_TOLERANCE",
    "STABILITY_MARGIN",
    "UNDAMPED_RATIO",
    "Observability",
    "ObserverDesign",
    "PSource",
    "check_sampling",
    "conventional_design",
    "design_observer",
    "measurement_matrix",
    "observability",
    "riccati_gain",
]

PSource = Literal["riccati", "lyapunov", "none", "kalman"]
"""Where a design's Lyapunov matrix P comes from (:class:`ObserverDesign`)."""

UNDAMPED_RATIO = 0.02
"""Error modes with a damping ratio below this are reported as nearly undamped."""

STABILITY_MARGIN = 1e-9
"""A discrete design is refused when its spectral radius is >= 1 - STABILITY_MARGIN."""

RICCATI_TOLERANCE = 1e-6
"""Largest accepted relative residual of eq. 17 (accurate solutions stay below 1e-8)."""

_PBH_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Observability:
    """Observability of (A, C).

    Attributes
    ----------
    observable : bool
        Every mode of A is seen by C (PBH test rank [λI - A; C] = nx).
    rank : int
        nx minus the number of modes that fail the test.
    condition : float
        Condition number (2-norm) of the observability matrix [C; C Â; ...; C Â^(nx-1)]
        of Â = A/ω_max, A scaled by its spectral radius so that powers stay bounded.
    weakest_eigenvalue : complex
        The eigenvalue of A with the smallest PBH margin.
    margin : float
        Its modal margin ‖C v‖ / ‖p‖ (see :func:`observability`), 0 when unobservable.
    """

    observable: bool
    rank: int
    condition: float
    weakest_eigenvalue: complex
    margin: float


def observability(A: np.ndarray, C: np.ndarray, positions: int | None = None) -> Observability:
    """Modal (PBH) observability test and scaled observability-matrix condition of (A, C).

    A is the first-order form of a mechanical system (``positions`` positions first,
    default nx // 2, then as many velocities, then states outside the mechanics such as
    the tip-sensor bias), so each eigenvector of the mechanics is v = [p; λp]. The margin
    of a mode is ‖C v‖ / ‖p‖: how strongly the measurement sees a mode of unit position
    amplitude (independent of its frequency); ‖C v‖ / ‖v‖ for a mode without positions.
    A zero margin is exactly a PBH rank loss of [λI - A; C].
    """
    nx = A.shape[0]
    eigenvalues, vectors = np.linalg.eig(A)
    position_norms = np.linalg.norm(vectors[: nx // 2 if positions is None else positions],
                                    axis=0)
    margins = (np.linalg.norm(C @ vectors, axis=0)
               / np.where(position_norms > 0.0, position_norms,
                          np.linalg.norm(vectors, axis=0)))
    weakest = int(np.argmin(margins))
    failing = int(np.count_nonzero(margins < _PBH_TOLERANCE))
    omega_max = max(np.abs(eigenvalues).max(), 1.0)
    scaled = A / omega_max
    powers = [C]
    for _ in range(nx - 1):
        powers.append(powers[-1] @ scaled)
    singular = np.linalg.svd(np.vstack(powers), compute_uv=False)
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
    return Observability(observable=failing == 0, rank=nx - failing, condition=condition,
                         weakest_eigenvalue=complex(eigenvalues[weakest]),
                         margin=float(margins[weakest]))


def measurement_matrix(model: ModalModel) -> np.ndarray:
    """C (2, nx): rows C_1 (slider position) and C_tip (the tip sensor: ω(L), + b with the
    tip-sensor bias state)."""
    return np.vstack((model.slider_row, model.tip_measurement_row))


def riccati_gain(model: ModalModel, Q: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """K_e and P from eq. 16–17: A P + P A^T - P C_1^T R^-1 C_1 P + Q = 0.

    The solver's answer is checked, not trusted: for weights many decades apart (e.g.
    ``R: 1e-300`` against Q of order 1) it returns a P that neither solves eq. 17 nor
    stabilizes A - K_e C_1, without an error of its own.

    Raises
    ------
    DesignError
        No stabilizing solution ((A, C_1) not detectable), or none the solver can compute
        accurately (relative residual above :data:`RICCATI_TOLERANCE`, not finite, or
        A - K_e C_1 not Hurwitz).
    """
    C1 = model.slider_row[None, :]
    allowed = ("weights whose ratio keeps eq. 17 well conditioned are allowed (max(Q)/R = "
               f"{np.abs(Q).max() / R:.3g} here; up to about 1e12 solves for the paper's arm)")
    try:
        P = solve_continuous_are(model.A.T, C1.T, Q, np.array([[R]]))
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"observer.riccati: eq. 17 has no stabilizing solution ({exc}); "
                          f"{allowed}") from None
    K_e = (C1 @ P)[0] / R
    with np.errstate(all="ignore"):
        terms = (model.A @ P, P @ model.A.T, np.outer(P @ C1[0], K_e), Q)
        residual = np.linalg.norm(terms[0] + terms[1] - terms[2] + Q)
        relative = residual / sum(np.linalg.norm(t) for t in terms)
        finite = bool(np.isfinite(relative) and np.isfinite(K_e).all())
        worst = np.linalg.eigvals(model.A - np.outer(K_e, C1[0])).real.max() if finite else 0.0
    if not finite or relative > RICCATI_TOLERANCE or worst >= 0.0:
        found = (f"relative residual {relative:.3g}, A - K_e C_1 has an eigenvalue with real "
                 f"part {worst:+.3g} 1/s" if finite else "its solution is not finite")
        raise DesignError(f"observer.riccati: eq. 17 has no accurate stabilizing solution for "
                          f"R = {R:g} ({found}); {allowed}")
    return K_e, P


@dataclass(frozen=True)
class ObserverDesign:
    """A complete observer design with everything the report needs.

    Attributes
    ----------
    model : ModalModel
    K_e, K_p : ndarray (nx,)
        Gains of eq. 14 on the slider-position and tip-deflection errors: continuous
        (state/s per m) for the paper's route, per sample (state per m) for ``kalman``.
    P : ndarray (nx, nx) or None
        Lyapunov matrix of eq. 18 (see module docstring for its source); None when an
        explicit K_e leaves A - K_e C_1 unstable.
    P_source : PSource
        ``riccati``, ``lyapunov``, ``none`` or ``kalman``.
    observability : Observability
        Of (A, C) with both measurements.
    error_eigenvalues : ndarray (nx,) complex
        Eigenvalues of A - K_e C_1 - K_p C_tip in 1/s (``kalman``: ln(z)/T of the discrete
        error eigenvalues z), ascending real part.
    lyapunov_min_eig : float or None
        Paper's route: smallest eigenvalue of the eq. 22 matrix (>= 0 means eq. 22
        holds), None without P. ``kalman``: :func:`.kalman.lyapunov_decrease`.
    discrete : DiscreteObserver
        With a gain schedule, the moving gain's matrices and the blend.
    route : Route
        ``paper`` or ``kalman``.
    kalman : KalmanConfig or None
        The process-noise weights of a ``kalman`` design.
    slow : ObserverDesign or None
        A gain schedule's slow design (``observer.schedule.slow``; the same model).
    certificate : BlendCertificate or None
        The common Lyapunov function of this design's and ``slow``'s error dynamics; None
        without a schedule, or when either is not stable (no search).
    """

    model: ModalModel
    K_e: np.ndarray
    K_p: np.ndarray
    P: np.ndarray | None
    P_source: PSource
    observability: Observability
    error_eigenvalues: np.ndarray
    lyapunov_min_eig: float | None
    discrete: DiscreteObserver
    route: Route = "paper"
    kalman: KalmanConfig | None = None
    slow: ObserverDesign | None = None
    certificate: BlendCertificate | None = None

    @property
    def error_modes(self) -> list[tuple[float, float]]:
        """(frequency Hz, damping ratio) of each error eigenvalue, in its order."""
        return [(abs(s) / (2 * np.pi), -s.real / abs(s) if s != 0 else 1.0)
                for s in self.error_eigenvalues]

    @property
    def undamped_error_modes(self) -> list[tuple[float, float]]:
        """The error modes with a damping ratio below :data:`UNDAMPED_RATIO`."""
        return [mode for mode in self.error_modes if mode[1] < UNDAMPED_RATIO]

    @property
    def is_conventional(self) -> bool:
        """True for K_p = 0 (the paper's conventional observer, CO)."""
        return not np.any(self.K_p)

    @property
    def spectral_radius(self) -> float:
        """Largest |z| of the discrete observer's eigenvalues (of Φ); < 1 - 1e-9 is stable."""
        return self.discrete.spectral_radius

    def without_schedule(self) -> ObserverDesign:
        """This design's moving gain alone, time-invariant (what ``tune`` scores)."""
        return replace(self, discrete=replace(self.discrete, blend=None), slow=None,
                       certificate=None)

    def refusal(self) -> str | None:
        """Why this design must not be used, or None when it is usable."""
        obs = self.observability
        if not obs.observable:
            return (f"unobservable: the mode at eigenvalue {_fmt_complex(obs.weakest_eigenvalue)}"
                    " 1/s is not seen by [Z, w(L)] (PBH margin "
                    f"{obs.margin:.3g}); a design observable from the slider position and "
                    "tip deflection is required")
        z = np.linalg.eigvals(self.discrete.Phi)
        worst = int(np.argmax(np.abs(z)))
        if abs(z[worst]) >= 1.0 - STABILITY_MARGIN:
            s = np.log(complex(z[worst])) / self.discrete.sample_time
            return (f"unstable: discrete observer eigenvalue {_fmt_complex(z[worst])} has "
                    f"|z| = {abs(z[worst]):.12f} (continuous {_fmt_complex(s)} 1/s); "
                    f"spectral radius < 1 - {STABILITY_MARGIN:g} is required")
        if self.slow is not None:
            return self._schedule_refusal(self.slow)
        return None

    def _schedule_refusal(self, slow: ObserverDesign) -> str | None:
        reason = slow.refusal()
        if reason is not None:
            return f"the slow gain of observer.schedule is {reason}"
        certificate = self.certificate
        if certificate is None or not certificate.certified:
            found = ("" if certificate is None else
                     f" (best found: ||Phi||_P = {certificate.norms[0]:.6g} moving, "
                     f"{certificate.norms[1]:.6g} slow)")
            return ("observer.schedule: no common Lyapunov function of the two gains' error "
                    f"dynamics was found{found}, so a gain blended every sample is not known "
                    "to converge; slow weights nearer observer.kalman's (a certificate with "
                    "both norms < 1) are required")
        return None

    def require_usable(self) -> None:
        """Raise :class:`DesignError` with the reason when :meth:`refusal` finds one."""
        reason = self.refusal()
        if reason is not None:
            raise DesignError(f"observer design refused: {reason}")


def design_observer(config: Config, model: ModalModel | None = None,
                    K_p: np.ndarray | None = None,
                    kalman: KalmanConfig | None = None) -> ObserverDesign:
    """Design the observer of ``config`` (K_p, or the Kalman weights, from the config
    unless given).

    Never raises for an unstable or unobservable result: the returned design says so in
    :meth:`ObserverDesign.refusal`, so the report can still be printed. Raises
    :class:`DesignError` when no gain exists (Riccati without accurate solution), when a
    modelled mode lies at or above the Nyquist frequency (:func:`check_sampling`), and
    when the gains overflow the discretization.
    """
    model = model or build_model(config.plant, config.model)
    obs_cfg = config.observer
    check_sampling(model, obs_cfg.sample_time)
    C = measurement_matrix(model)
    if obs_cfg.kalman is not None:
        moving = _kalman_design(config, model, C, kalman or obs_cfg.kalman, slice(None))
        schedule = obs_cfg.schedule
        return moving if schedule is None else _scheduled(
            moving, _kalman_design(config, model, C, schedule.slow, slice(None),
                                   key="observer.schedule.slow"),
            schedule.speeds)
    P: np.ndarray | None
    P_source: PSource
    if obs_cfg.riccati is not None:
        K_e, P = riccati_gain(model, np.array(obs_cfg.riccati.Q), obs_cfg.riccati.R)
        P_source = "riccati"
    else:
        K_e = np.array(obs_cfg.K_e)
        P = _lyapunov_matrix(model.A - np.outer(K_e, model.slider_row))
        P_source = "lyapunov" if P is not None else "none"
    K_p = np.array(obs_cfg.K_p if K_p is None else K_p, dtype=float)
    gain = np.column_stack((K_e, K_p))
    discrete = discretize_observer(model.A, model.B, gain, C, obs_cfg.sample_time)
    if not all(np.isfinite(m).all() for m in (discrete.Phi, discrete.Gamma_u, discrete.Gamma_y)):
        raise DesignError(f"observer: the discrete observer of these gains is not finite "
                          f"(exp((A - K C) T) overflows float64; largest gain "
                          f"{np.abs(gain).max():.3g}); gains whose error eigenvalues s keep "
                          "|s| * observer.sample_time far below 700 are allowed")
    error_eig = np.linalg.eigvals(model.A - gain @ C)
    return ObserverDesign(
        model=model, K_e=K_e, K_p=K_p, P=P, P_source=P_source,
        observability=observability(model.A, C, model.modes + 1),
        error_eigenvalues=error_eig[np.lexsort((error_eig.imag, error_eig.real))],
        lyapunov_min_eig=None if P is None else _eq22_min_eig(K_p, model.tip_row, P),
        discrete=discrete,
    )


def conventional_design(config: Config, design: ObserverDesign) -> ObserverDesign:
    """The conventional observer (CO) next to ``design``: no tip-deflection feedback.

    Paper's route: the same K_e with K_p = 0. ``kalman``: the steady-state Kalman filter
    of the same noise model that measures the slider position only (the best observer
    that does not use the tip sensor).
    """
    if design.kalman is None:
        return design_observer(config, design.model, K_p=np.zeros_like(design.K_p))
    model = design.model
    if not model.tip_bias:
        return _kalman_design(config, model, measurement_matrix(model), design.kalman,
                              slice(0, 1))
    # the tip sensor's bias is no state of an observer that does not read the tip sensor
    # (nor one it could detect): designed without it, the CO holds b̂ at 0
    without = replace(model, tip_bias=False, A=model.A[:-1, :-1], B=model.B[:-1])
    return _with_held_bias(_kalman_design(config, without, measurement_matrix(without),
                                          design.kalman, slice(0, 1)), model)


def _with_held_bias(design: ObserverDesign, model: ModalModel) -> ObserverDesign:
    """``design`` of the model without the tip-sensor bias, in the state of ``model`` (the
    bias last): b̂ stays 0 (its rows of Φ, Γ and the gains are zero)."""
    nx = model.state_dim

    def square(matrix: np.ndarray, corner: float = 0.0) -> np.ndarray:
        grown = np.zeros((nx, nx))
        grown[:-1, :-1] = matrix
        grown[-1, -1] = corner
        return grown

    def rows(matrix: np.ndarray) -> np.ndarray:
        grown = np.zeros((nx, *matrix.shape[1:]))
        grown[:-1] = matrix
        return grown

    discrete = design.discrete
    assert design.P is not None and discrete.blend is None
    return replace(
        design, model=model, K_e=rows(design.K_e), K_p=rows(design.K_p), P=square(design.P),
        discrete=replace(discrete, Phi=square(discrete.Phi), Gamma_u=rows(discrete.Gamma_u),
                         Gamma_y=rows(discrete.Gamma_y), C=measurement_matrix(model),
                         A_d=square(discrete.A_d, corner=1.0), B_d=rows(discrete.B_d)))


def _kalman_design(config: Config, model: ModalModel, C: np.ndarray, kalman: KalmanConfig,
                   measured: slice, key: str = "observer.kalman") -> ObserverDesign:
    T = config.observer.sample_time
    noise = config.observer.noise
    assert noise is not None, "the config requires observer.noise with kalman"
    gain = kalman_gain(model, C, kalman, noise, T, measured, key)
    Phi = gain.A_d - gain.L @ C
    z = np.linalg.eigvals(Phi).astype(complex)
    s = np.log(z) / T
    return ObserverDesign(
        model=model, K_e=gain.L[:, 0], K_p=gain.L[:, 1], P=gain.P, P_source="kalman",
        observability=observability(model.A, C, model.modes + 1),
        error_eigenvalues=s[np.lexsort((s.imag, s.real))],
        lyapunov_min_eig=lyapunov_decrease(Phi, gain.P),
        discrete=DiscreteObserver(sample_time=T, Phi=Phi, Gamma_u=gain.B_d, Gamma_y=gain.L,
                                  C=C, A_d=gain.A_d, B_d=gain.B_d),
        route="kalman", kalman=kalman,
    )


def _scheduled(moving: ObserverDesign, slow: ObserverDesign,
               speeds: tuple[float, float]) -> ObserverDesign:
    """``moving`` with the gain schedule towards ``slow`` (module doc)."""
    vertices = (moving.discrete.Phi, slow.discrete.Phi)
    stable = all(d.refusal() is None for d in (moving, slow))
    velocity = np.flatnonzero(moving.model.velocity_row)
    assert velocity.size == 1 and moving.model.velocity_row[velocity[0]] == 1.0, \
        "dZ/dt is a state of the model"
    blend = GainBlend(gain_step=slow.discrete.Gamma_y - moving.discrete.Gamma_y,
                      velocity_state=int(velocity[0]), speeds=speeds)
    return replace(moving, discrete=replace(moving.discrete, blend=blend), slow=slow,
                   certificate=common_lyapunov(vertices) if stable else None)


def check_sampling(model: ModalModel, sample_time: float) -> None:
    """Refuse a model whose mode lies at or above the Nyquist frequency 1/(2T).

    The discrete observer sees such a mode only at the samples, where it aliases to a lower
    frequency: the estimate of its deflection between the samples (and of its velocity) is
    not the beam's.

    Raises
    ------
    DesignError
        Naming the mode, its frequency, the Nyquist frequency and the sample time needed.
    """
    nyquist = 0.5 / sample_time
    for number, frequency in enumerate(model.frequencies_hz(), 1):
        if frequency >= nyquist:
            raise DesignError(
                f"observer design refused: mode {number} of the model ({frequency:.6g} Hz) "
                f"lies above the Nyquist frequency {nyquist:.6g} Hz of observer.sample_time = "
                f"{sample_time:g} s, so the discrete observer would alias it; "
                f"observer.sample_time < 1/(2 f) = {0.5 / frequency:.3g} s (or fewer "
                "model.modes) is required")


def _lyapunov_matrix(A_ke: np.ndarray) -> np.ndarray | None:
    """P > 0 with A_ke P + P A_ke^T + I = 0, or None when A_ke is not Hurwitz."""
    if np.linalg.eigvals(A_ke).real.max() >= 0.0:
        return None
    return solve_continuous_lyapunov(A_ke, -np.eye(A_ke.shape[0]))


def _eq22_min_eig(K_p: np.ndarray, tip_row: np.ndarray, P: np.ndarray) -> float:
    """Smallest eigenvalue of (K_p C_tip P)^T + K_p C_tip P (eq. 22 with n modes)."""
    coupling = np.outer(K_p, tip_row) @ P
    return float(np.linalg.eigvalsh(coupling + coupling.T).min())


def _fmt_complex(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.6g}{z.imag:+.6g}j" if z.imag else f"{z.real:.6g}"

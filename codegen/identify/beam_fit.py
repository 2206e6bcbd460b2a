"""Fit of the beam's parameters to the measured tip deflection, the measured slider motion
being the input.

Whatever moves the slider (drive force, guide friction, the position controller), the beam
clamped on it obeys the flexible rows of the FE equations (:mod:`tflm_codegen.model.fe_plant`):

    M_ff q̈ + C_ff q̇ + K_ff q = −M_fZ Z̈,        w(L) = q[tip],

so the slider position Z(t), which the encoder measures to a micrometre, drives it, and the
fit of ``payload_mass``, ``youngs_modulus`` (the stiffness EI = E I with I as configured) and
``structural_damping`` needs neither a friction model nor the controller. (Simulating the
slider from the recorded force instead integrates every force error twice; the slider's own
balance of forces is fitted afterwards, :mod:`tflm_codegen.identify.friction_fit`.)

Model: the FE beam of ``plant.fe_elements`` elements, reduced to its clamped modes below
half the Nyquist frequency (at least 2; the static share of the others in w(L) is below
1e-8 m per m/s² for the shipped arm). Z between samples is the not-a-knot cubic spline
through them; the modal equations driven by its derivatives [Z, Ż, Z̈, Z⃛] (the last
constant over a sample) are discretized exactly. The log must start with the arm at rest:
the model starts undeformed.

Fit: :func:`scipy.optimize.least_squares` on w(L) measured − simulated. A lightly damped
mode rings through the whole log, so a start whose frequency is off by a few per cent lies
in another cycle's valley of the plain output error. The fit therefore continues over
segment lengths (:data:`_SEGMENTS_S`: 0.1, 0.25, 0.5 and 1 s) and removes from each segment
the free response of the model's modes (a least-squares fit of their initial conditions:
variable projection), so that a short segment scores the shape of the response, not the
phase accumulated before it; a grid over payload x Young's modulus on 0.1 s segments gives
the start. The final fit keeps 1 s segments rather than the whole log: the model is driven
by the *measured* Z, whose encoder noise makes its lightly damped modes ring more and more
over a long run (the arm never felt that noise), and over the whole log this biased the
payload by 2–5 of its own standard deviations on simulated logs; per-segment projection
resets the ringing every second (then within 1.3).

Intervals: a parametric bootstrap of the final fit. The fitted arm is driven by the
measured Z smoothed (a 9-sample cubic Savitzky–Golay filter: the bootstrap's noise-free
motion), the encoder noise (its standard deviation estimated from the third differences of
Z) and the tip noise (the final residual's RMS) are drawn :data:`BOOTSTRAP_DRAWS` times
(fixed seed), and each such log is refitted from the fitted values; the covariance of the
refits is the values' covariance. Refits, not a linearization: the measured input makes the
estimator nonlinear in the noise, and both the Jacobian's covariance and one-step refits
left 17–25 % of the true values outside their 95 % intervals on simulated logs, the full
refits 4 % (24 logs, six arms, four seeds). ``benchmarks/identify.py`` measures it again.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.linalg
import scipy.optimize
import scipy.signal

from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.model.fe_plant import fe_matrices

__all__ = ["BEAM_PARAMETERS", "BOOTSTRAP_DRAWS", "BeamFit", "BeamModel", "SliderMotion",
           "encoder_noise", "fit_beam"]

BEAM_PARAMETERS = ("payload_mass", "youngs_modulus", "structural_damping")
"""The plant values this fit can free (``PlantConfig`` fields, SI)."""
BOOTSTRAP_DRAWS = 12
"""Refits on simulated logs of the fitted arm, for the intervals (module doc)."""

_SEGMENTS_S = (0.1, 0.25, 0.5, 1.0)
"""Segment lengths of the continuation, s; the last one is the final fit's."""
_GRID = 7
_DAMPING_SEGMENT_S = 0.5
"""Shortest segments on which the damping is fitted, s."""
_SMOOTHING = 9
"""Savitzky–Golay window (samples, cubic) of the bootstrap's noise-free slider motion."""


@dataclass(frozen=True)
class SliderMotion:
    """The measured slider position as a cubic spline through its samples.

    Attributes
    ----------
    samples : numpy.ndarray
        Z_k in m, shape (N,), one per sample time.
    intervals : numpy.ndarray
        Shape (N - 1, 4): [Z, Ż, Z̈, Z⃛] of the spline at the start of interval k (m, m/s,
        m/s², m/s³; Z⃛ is constant over the interval).
    velocity, acceleration : numpy.ndarray
        Ż and Z̈ of the spline at every sample, shape (N,).
    sample_time : float
        s.
    """

    samples: np.ndarray
    intervals: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    sample_time: float

    @classmethod
    def from_samples(cls, samples: np.ndarray, sample_time: float) -> SliderMotion:
        """The spline through ``samples`` (m) taken every ``sample_time`` s (at least 4)."""
        z = np.asarray(samples, dtype=float)
        t = np.arange(z.size) * sample_time
        spline = scipy.interpolate.CubicSpline(t, z)
        c = spline.c                       # rows: cubic, quadratic, linear, constant
        intervals = np.column_stack([c[3], c[2], 2.0 * c[1], 6.0 * c[0]])
        return cls(z, intervals, spline(t, 1), spline(t, 2), float(sample_time))


class BeamModel:
    """The reduced clamped beam of ``plant`` driven by the slider motion (module doc).

    Parameters
    ----------
    plant : PlantConfig
        The arm (its slider values do not enter).
    sample_time : float
        s.
    """

    def __init__(self, plant: PlantConfig, sample_time: float) -> None:
        self.sample_time = float(sample_time)
        mass, stiffness, damping = fe_matrices(plant, plant.fe_elements)
        m_ff, m_fz = mass[1:, 1:], mass[1:, 0]
        omega2, shapes = scipy.linalg.eigh(stiffness[1:, 1:], m_ff)   # mass-normalized
        modes = max(2, int(np.sum(np.sqrt(np.clip(omega2, 0.0, None))
                                  < 0.5 * np.pi / sample_time)))
        shapes, omega2 = shapes[:, :modes], omega2[:modes]
        tip = np.zeros(m_ff.shape[0])
        tip[-2] = 1.0
        participation = shapes.T @ m_fz            # eta'' + C eta' + K eta = -p Z''
        modal_damping = shapes.T @ damping[1:, 1:] @ shapes
        tip_row = tip @ shapes
        # eta~ = eta + p Z removes Z'' from the input: eta~'' = -K (eta~ - p Z) - C (eta~' - p Ż)
        n = 2 * modes
        system = np.zeros((n + 4, n + 4))
        system[:modes, modes:n] = np.eye(modes)
        system[modes:n, :modes] = -np.diag(omega2)
        system[modes:n, modes:n] = -modal_damping
        system[modes:n, n] = omega2 * participation
        system[modes:n, n + 1] = modal_damping @ participation
        system[n, n + 1] = system[n + 1, n + 2] = system[n + 2, n + 3] = 1.0  # the spline
        discrete = scipy.linalg.expm(system * sample_time)
        self.eigenvalues, vectors = np.linalg.eig(system[:n, :n])
        self._poles = np.exp(self.eigenvalues * sample_time)
        self._input = np.linalg.solve(vectors, discrete[:n, n:])
        self._start = np.linalg.solve(vectors, np.concatenate([participation,
                                                               np.zeros(modes)]))
        self._tip = np.concatenate([tip_row, np.zeros(modes)]) @ vectors
        self._momentum = np.concatenate([np.zeros(modes), participation]) @ vectors
        self._tip_feedthrough = float(tip_row @ participation)
        self._momentum_feedthrough = float(participation @ participation)
        self.frequencies_hz = np.sqrt(omega2) / (2.0 * np.pi)

    def response(self, motion: SliderMotion) -> tuple[np.ndarray, np.ndarray]:
        """w(L) in m and the beam's momentum relative to the slider, ∫ρA ẇ dx + m_t ẇ(L)
        in N s, at every sample, from rest and undeformed at the first sample."""
        states = self._modal_states(motion)
        return (self._tip.dot(states).real - self._tip_feedthrough * motion.samples,
                self._momentum.dot(states).real
                - self._momentum_feedthrough * motion.velocity)

    def tip_response(self, motion: SliderMotion) -> np.ndarray:
        """w(L) in m of :meth:`response` alone."""
        return (self._tip.dot(self._modal_states(motion)).real
                - self._tip_feedthrough * motion.samples)

    def _modal_states(self, motion: SliderMotion) -> np.ndarray:
        """The modal coordinates at every sample, shape (2 modes, N), complex."""
        drive = self._input @ motion.intervals.T
        start = self._start * motion.samples[0]
        states = np.empty((self._poles.size, motion.samples.size), dtype=complex)
        states[:, 0] = start
        for i, pole in enumerate(self._poles):
            states[i, 1:] = scipy.signal.lfilter([1.0], [1.0, -pole], drive[i],
                                                 zi=[pole * start[i]])[0]
        return states

    def free_basis(self, length: int) -> np.ndarray:
        """Orthonormal columns spanning a constant and every mode's free response over
        ``length`` samples, shape (length, 2 modes + 1)."""
        ringing = self.eigenvalues[self.eigenvalues.imag > 0.0]
        powers = np.exp(np.outer(np.arange(length) * self.sample_time, ringing))
        basis = np.column_stack([np.ones(length), powers.real, powers.imag])
        return np.linalg.qr(basis)[0]


@dataclass(frozen=True)
class BeamFit:
    """The fitted beam.

    Attributes
    ----------
    names : tuple of str
        The freed parameters (of :data:`BEAM_PARAMETERS`), in this order below.
    values : numpy.ndarray
        Their fitted values (SI).
    covariance : numpy.ndarray
        Their covariance (module doc), SI² units.
    plant : PlantConfig
        The input plant with the fitted values.
    simulated : numpy.ndarray
        The fitted model's w(L) in m, simulated from rest over the whole record.
    momentum : numpy.ndarray
        The fitted model's beam momentum relative to the slider, N s.
    residual_rms, encoder_noise : float
        RMS of measured − simulated w(L), and the encoder noise estimated from Z, m.
    evaluations : int
        Model simulations spent.
    """

    names: tuple[str, ...]
    values: np.ndarray
    covariance: np.ndarray
    plant: PlantConfig
    simulated: np.ndarray
    momentum: np.ndarray
    residual_rms: float
    encoder_noise: float
    evaluations: int


def encoder_noise(samples: np.ndarray) -> float:
    """Standard deviation in m of white noise on Z from its third differences (robust: the
    median absolute value; a smooth motion's own third differences are far smaller)."""
    third = np.diff(np.asarray(samples, dtype=float), 3)
    return float(np.median(np.abs(third)) / 0.6745 / np.sqrt(20.0))


class _Problem:
    """The residual of one set of free values on one log, counting its simulations."""

    def __init__(self, plant: PlantConfig, names: Sequence[str], motion: SliderMotion,
                 tip: np.ndarray) -> None:
        self.plant, self.names, self.motion, self.tip = plant, tuple(names), motion, tip
        self.evaluations = 0

    def model(self, values: np.ndarray) -> tuple[PlantConfig, BeamModel]:
        plant = self.plant.with_values({n: float(v) for n, v in zip(self.names, values,
                                                                    strict=True)})
        return plant, BeamModel(plant, self.motion.sample_time)

    def residual(self, values: np.ndarray, segment: int) -> np.ndarray:
        """measured − simulated w(L) with each segment's free response projected out."""
        self.evaluations += 1
        _, model = self.model(values)
        residual = self.tip - model.tip_response(self.motion)
        return _project(residual, model, segment)


def _project(residual: np.ndarray, model: BeamModel, segment: int) -> np.ndarray:
    """``residual`` cut into segments of ``segment`` samples (a rest shorter than one is
    left out), each without its part in the span of the model's free responses."""
    length = min(segment, residual.size)
    count = residual.size // length
    basis = model.free_basis(length)
    parts = residual[:count * length].reshape(count, length).T
    return (parts - basis @ (basis.T @ parts)).T.ravel()


def fit_beam(plant: PlantConfig, names: Sequence[str], motion: SliderMotion,
             tip: np.ndarray,
             progress: Callable[[str], None] | None = None) -> BeamFit:
    """Fit the beam parameters ``names`` (of :data:`BEAM_PARAMETERS`) to the measured tip
    deflection ``tip`` (m, one per sample of ``motion``), starting from ``plant``.

    ``progress`` gets a short text at each stage.
    """
    names = tuple(n for n in BEAM_PARAMETERS if n in names)
    problem = _Problem(plant, names, motion, np.asarray(tip, dtype=float))
    values = np.array([getattr(plant, n) for n in names], dtype=float)
    lower, upper, scale = _box(plant, names)
    segments = [min(round(s / motion.sample_time), motion.samples.size)
                for s in _SEGMENTS_S]
    if names:
        values = _grid_start(problem, values, segments[0])
        for segment in segments:
            if progress is not None:
                progress(f"{segment * motion.sample_time:g} s segments")
            last = segment == segments[-1]
            # short segments hardly see the damping (a decay over many cycles): held there
            held = [i for i, n in enumerate(names) if n == "structural_damping"
                    and segment * motion.sample_time < _DAMPING_SEGMENT_S]
            values = _least_squares(problem, values, segment, lower, upper, scale,
                                    1e-8 if last else 1e-4, held)
    covariance = _covariance(problem, values, segments[-1], lower, upper, scale,
                             progress)
    fitted, model = problem.model(values)
    simulated, momentum = model.response(motion)
    return BeamFit(names=names, values=values, covariance=covariance, plant=fitted,
                   simulated=simulated, momentum=momentum,
                   residual_rms=float(np.sqrt(np.mean((problem.tip - simulated) ** 2))),
                   encoder_noise=encoder_noise(motion.samples),
                   evaluations=problem.evaluations)


def _box(plant: PlantConfig, names: Sequence[str]
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds and typical sizes (SI) of the free values: physical, far wider than any
    data sheet error."""
    total = plant.total_mass
    box = {"payload_mass": (0.0, 20.0 * total, max(plant.payload_mass, 0.01 * total) * 0.1),
           "youngs_modulus": (0.2 * plant.youngs_modulus, 5.0 * plant.youngs_modulus,
                              0.02 * plant.youngs_modulus),
           "structural_damping": (0.0, 100.0, max(plant.structural_damping, 1e-3) * 0.5)}
    rows = np.array([box[n] for n in names]).reshape(-1, 3)
    return rows[:, 0], rows[:, 1], rows[:, 2]


def _grid_start(problem: _Problem, values: np.ndarray, segment: int) -> np.ndarray:
    """The best point of a grid over payload x Young's modulus (the free ones) on short
    segments, the other values kept."""
    axes = {"payload_mass": np.geomspace(0.4, 2.5, _GRID),
            "youngs_modulus": np.geomspace(0.8, 1.25, _GRID)}
    free = [i for i, n in enumerate(problem.names) if n in axes]
    if not free:
        return values
    best, best_cost = values, np.inf
    for factors in np.array(np.meshgrid(*(axes[problem.names[i]] for i in free))
                            ).reshape(len(free), -1).T:
        trial = values.copy()
        # a payload of 0 has no scale: the grid steps it by (factor - 1) kg instead
        trial[free] = values[free] * factors if values[free].all() else \
            values[free] + factors - 1.0
        cost = float(np.sum(problem.residual(trial, segment) ** 2))
        if cost < best_cost:
            best, best_cost = trial, cost
    return best


def _least_squares(problem: _Problem, values: np.ndarray, segment: int,
                   lower: np.ndarray, upper: np.ndarray, scale: np.ndarray,
                   tolerance: float = 1e-6, held: Sequence[int] = ()) -> np.ndarray:
    """The least-squares fit on ``segment``-sample segments from ``values``, the values
    at the indices ``held`` kept."""
    free = np.array([i not in held for i in range(values.size)])

    def residual(part: np.ndarray) -> np.ndarray:
        full = values.copy()
        full[free] = part
        return problem.residual(full, segment)

    start = np.clip(values, lower, upper)[free]
    fitted = values.copy()
    fitted[free] = scipy.optimize.least_squares(
        residual, start, bounds=(lower[free], upper[free]), x_scale=scale[free],
        diff_step=1e-4,  # type: ignore[arg-type]  # a scalar is broadcast; the stubs want arrays
        ftol=tolerance, xtol=tolerance).x
    return fitted


def _covariance(problem: _Problem, values: np.ndarray, segment: int, lower: np.ndarray,
                upper: np.ndarray, scale: np.ndarray,
                progress: Callable[[str], None] | None) -> np.ndarray:
    """Parametric bootstrap of the final fit (module doc), SI."""
    if not problem.names:
        return np.zeros((0, 0))
    if progress is not None:
        progress("intervals")
    sample_time = problem.motion.sample_time
    smooth = scipy.signal.savgol_filter(problem.motion.samples, _SMOOTHING, 3)
    _, model = problem.model(values)
    clean = model.tip_response(SliderMotion.from_samples(smooth, sample_time))
    tip_noise = float(np.sqrt(np.mean(problem.residual(values, segment) ** 2)))
    encoder = encoder_noise(problem.motion.samples)
    rng = np.random.default_rng(0)
    refits = []
    for _ in range(BOOTSTRAP_DRAWS):
        measured = smooth + rng.normal(0.0, encoder, smooth.size)
        again = _Problem(problem.plant, problem.names,
                         SliderMotion.from_samples(measured, sample_time),
                         clean + rng.normal(0.0, tip_noise, smooth.size))
        refits.append(_least_squares(again, values, segment, lower, upper, scale, 1e-5)
                      / scale)
        problem.evaluations += again.evaluations
    return np.atleast_2d(np.cov(np.array(refits).T)) * np.outer(scale, scale)

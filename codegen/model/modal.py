r"""Assumed-modes model of the TFLM (paper section 2, eq. 1–12).

Conventions
-----------
* Units SI; x in m measured from the clamp on the slider, 0 <= x <= L.
* State x = [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt] (paper eq. 12), followed by the force
  disturbance d (N) when ``model.force_disturbance`` is set and by the tip-sensor bias b
  (m) when ``model.tip_bias`` is (see below).
* Deflection relative to the slider: w(x, t) = sum_i phi_i(x) q_i(t) (eq. 1).

Mode shapes and normalization
-----------------------------
The shapes phi_i are modes of the beam clamped on the slider (:mod:`.mode_shapes`):
``loaded`` (default) for the beam carrying its payload, ``cantilever`` for the paper's
eq. 2 (no tip mass). Eq. 2 as printed evaluates its ratio at x and subtracts it; neither
satisfies phi'' = phi''' = 0 at the free end. The form used here evaluates it at L: the
textbook shape cosh - cos - sigma (sinh - sin). The shapes are normalized in the mass of
the loaded beam,

.. math:: \int_0^L \phi_i\phi_j\,dx + \mu\,\phi_i(L)\phi_j(L) = \delta_{ij},\qquad
          \mu = m_t/(\rho A)\ (0\ \text{for the cantilever basis}),\qquad \phi_i(L) > 0,

in m^-1/2, so q_i has units m^{3/2}, and EI ∫phi_i'' phi_j'' dx = rho A lambda_i^2 delta_ij
with lambda_i = beta_i^2 sqrt(EI/(rho A)), the basis's own (slider-locked) frequencies.

How eq. 10–11 follow
--------------------
Multiplying eq. 9 by phi_i and integrating over [0, L] with the cantilever normalization
(mu = 0) turns :math:`\int\rho A\phi_i\phi_j\ddot q_j` into :math:`\rho A\ddot q_i`, the
damping into :math:`\mu_s\dot q_i` and the stiffness into :math:`\rho A\lambda_i^2 q_i`;
the slider term becomes :math:`m_i\ddot Z` with :math:`m_i = \rho A\int_0^L\phi_i\,dx`:
that is eq. 10 = 11b (``paper`` formulation, no payload terms in 11b; cantilever basis
only). Eq. 8 with the same m_i is 11a.

The ``consistent`` formulation takes mass and stiffness directly from the energies eq. 3–4
with the payload in every term: the kinetic energy gives the symmetric mass matrix

.. math::
    \mathbf M = \begin{bmatrix} a & b^T \\ b & \rho A\,G + m_t\phi(L)\phi(L)^T\end{bmatrix},
    \quad a = m_b + \rho A L + m_t,\quad b_i = m_i + m_t\phi_i(L),\quad
    G_{ij} = \int_0^L\phi_i\phi_j\,dx

(the lower block is rho A I + m_t phi(L) phi(L)^T for the cantilever basis and rho A I
for the loaded one), the potential energy gives :math:`\mathrm{diag}(0, \rho A\lambda_i^2)`
and the virtual work eq. 5 the damping :math:`\mathrm{diag}(v_c, \mu_s G)`.

Both formulations are written as eq. 12: :math:`\mathbf M\ddot{\mathbf q} = \mathbf K\mathbf q
+ \mathbf N\dot{\mathbf q} + \Lambda F` with K = -diag(0, d_i), N = -diag(e, mu_s G).

Force disturbance
-----------------
With ``model.force_disturbance`` the state ends with d (N): an unknown force on the slider
that acts like F (guide friction beyond the viscous model, cable drag, force offsets),
dd/dt = 0 in the model; the Kalman design (:mod:`tflm_codegen.design.kalman`) gives it a
random walk so that the observer tracks it from the slider position.

Tip-sensor bias
---------------
With ``model.tip_bias`` the state ends with b (m): the tip sensor reads ω(L) + b
(:attr:`ModalModel.tip_measurement_row`), db/dt = 0 in the model (a random walk in the
Kalman design). Every estimate of a deflection leaves b out (:meth:`ModalModel.
deflection_rows`). b is told apart from a deflection by the dynamics: a static deflection
needs a static acceleration of the slider, which the encoder sees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tflm_codegen.config.plant import Formulation, ModelConfig, PlantConfig
from tflm_codegen.errors import DesignError
from tflm_codegen.model.mode_shapes import ModeShapes, mode_shapes
from tflm_codegen.model.numerics import checked_numerics

__all__ = ["ModalModel", "build_model", "state_order"]


def state_order(disturbance: bool, tip_bias: bool = False) -> str:
    """The state order as text, e.g. ``[Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt, d]``."""
    return ("[Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt" + (", d" if disturbance else "")
            + (", b" if tip_bias else "") + "]")


@dataclass(frozen=True)
class ModalModel:
    """The n-mode assumed-modes model and its state-space form (eq. 12).

    Attributes
    ----------
    plant : PlantConfig
    formulation : Formulation
        ``consistent`` or ``paper``.
    shapes : ModeShapes
        The mode basis (``loaded`` or ``cantilever``) and its wave numbers.
    disturbance : bool
        The state has the force disturbance d (N) after the velocities.
    tip_bias : bool
        The state ends with the tip-sensor bias b (m).
    natural_frequencies : ndarray (n,)
        λ_i = β_i^2 sqrt(EI/(ρA)) in rad/s: the basis's own frequencies (slider locked;
        with the payload for ``loaded``, without it for ``cantilever``).
    tip_values : ndarray (n,)
        φ_i(L) in m^-1/2.
    modal_masses : ndarray (n,)
        m_i = ρA ∫φ_i dx in kg m^-1/2.
    M, K, N : ndarray (n+1, n+1)
        Mass, (negated) stiffness and (negated) damping matrices of eq. 12.
    A : ndarray (nx, nx), B : ndarray (nx,)
        Continuous state-space matrices, nx = 2n+2 (+1 with the disturbance, +1 with the
        tip-sensor bias); B maps the force F in N.
    """

    plant: PlantConfig
    formulation: Formulation
    shapes: ModeShapes
    disturbance: bool
    tip_bias: bool
    natural_frequencies: np.ndarray
    tip_values: np.ndarray
    modal_masses: np.ndarray
    M: np.ndarray
    K: np.ndarray
    N: np.ndarray
    A: np.ndarray
    B: np.ndarray

    @property
    def modes(self) -> int:
        return self.shapes.count

    @property
    def beta(self) -> np.ndarray:
        """Wave numbers β_i in 1/m."""
        return self.shapes.beta

    @property
    def state_dim(self) -> int:
        """nx = 2n+2, plus 1 with the force disturbance, plus 1 with the tip-sensor bias."""
        return 2 * self.modes + 2 + int(self.disturbance) + int(self.tip_bias)

    @property
    def disturbance_index(self) -> int:
        """Index of d in the state (with ``disturbance``)."""
        return 2 * self.modes + 2

    @property
    def state_order(self) -> str:
        return state_order(self.disturbance, self.tip_bias)

    def mode_shapes(self, x: float | Sequence[float]) -> np.ndarray:
        """φ_i(x) for each x (m), shape (len(x), n), in m^-1/2."""
        return self.shapes(x)

    def deflection_rows(self, x: float | Sequence[float]) -> np.ndarray:
        """Rows mapping the state to w(x) = Σ φ_i(x) q_i, shape (len(x), nx)."""
        shapes = self.mode_shapes(x)
        rows = np.zeros((shapes.shape[0], self.state_dim))
        rows[:, 1:self.modes + 1] = shapes
        return rows

    @property
    def slider_row(self) -> np.ndarray:
        """C_1 = [1, 0, ..., 0]: the slider-position measurement row (eq. 15)."""
        row = np.zeros(self.state_dim)
        row[0] = 1.0
        return row

    @property
    def tip_row(self) -> np.ndarray:
        """Row mapping the state to the tip deflection ω(L) = Σ φ_i(L) q_i."""
        return self.deflection_rows(self.plant.length)[0]

    @property
    def tip_measurement_row(self) -> np.ndarray:
        """C_tip: the row of the tip sensor's reading, ω(L) (+ b with ``tip_bias``)."""
        row = self.tip_row
        if self.tip_bias:
            row[-1] = 1.0
        return row

    @property
    def velocity_row(self) -> np.ndarray:
        """Row selecting the slider velocity dZ/dt."""
        row = np.zeros(self.state_dim)
        row[self.modes + 1] = 1.0
        return row

    def frequencies_hz(self) -> np.ndarray:
        """Undamped flexible natural frequencies of the model (Hz), slider free, ascending.

        Eigenvalues of -M^-1 K; the rigid-body (zero) mode of the free slider is dropped.
        """
        omega_sq = np.linalg.eigvals(np.linalg.solve(self.M, -self.K)).real
        omega_sq = np.sort(omega_sq)[1:]
        return np.sqrt(np.clip(omega_sq, 0.0, None)) / (2 * np.pi)


def build_model(plant: PlantConfig, model: ModelConfig) -> ModalModel:
    """Assemble the assumed-modes model of eq. 11–12 for ``model.modes`` modes.

    Raises
    ------
    ValueError
        ``paper`` formulation with a basis other than ``cantilever`` (eq. 11 is written
        for the cantilever shapes; the config refuses it first).
    DesignError
        The model of these plant values is singular or not finite.
    """
    if model.formulation == "paper" and model.basis != "cantilever":
        raise ValueError("the paper formulation (eq. 11) needs the cantilever basis")
    # values far outside any physical scale (a beam of 1e-37 kg/m) make the shapes or the
    # mass matrix singular: checked below
    with checked_numerics():
        try:
            built = _assemble(plant, model)
        except np.linalg.LinAlgError:
            built = None
    if built is None or not all(np.isfinite(a).all() for a in (built.A, built.B, built.M,
                                                               built.tip_values)):
        raise DesignError(f"the assumed-modes model (eq. 11-12) of plant is singular or not "
                          f"finite (rho A = {plant.mass_per_length:g} kg/m, EI = "
                          f"{plant.bending_stiffness:g} N m^2, payload {plant.payload_mass:g} "
                          f"kg, slider {plant.slider_mass:g} kg); plant values of a physical "
                          "scale are required")
    return built


def _assemble(plant: PlantConfig, model: ModelConfig) -> ModalModel:
    """The matrices of :func:`build_model` (not checked)."""
    n = model.modes
    rho_a = plant.mass_per_length
    shapes = mode_shapes(model.basis, n, plant.length, rho_a, plant.payload_mass)
    lam = shapes.beta**2 * np.sqrt(plant.bending_stiffness / rho_a)
    tip = shapes(plant.length)[0]
    gram = shapes.gram()
    m_modal = rho_a * shapes.integrals()
    b = m_modal + plant.payload_mass * tip

    M = np.zeros((n + 1, n + 1))
    M[0, 0] = plant.total_mass
    M[0, 1:] = b
    if model.formulation == "paper":
        M[1:, 0] = m_modal
        M[1:, 1:] = rho_a * np.eye(n)
        beam_damping = plant.structural_damping * np.eye(n)
    else:
        M[1:, 0] = b
        M[1:, 1:] = rho_a * gram + plant.payload_mass * np.outer(tip, tip)
        beam_damping = plant.structural_damping * gram
    K = -np.diag(np.concatenate(([0.0], rho_a * lam**2)))
    N = np.zeros((n + 1, n + 1))
    N[0, 0] = -plant.guide_friction
    N[1:, 1:] = -beam_damping
    force_input = np.zeros(n + 1)
    force_input[0] = 1.0
    force_column = np.linalg.solve(M, force_input)

    positions, velocities = slice(0, n + 1), slice(n + 1, 2 * n + 2)
    nx = model.state_dim
    A = np.zeros((nx, nx))
    A[positions, velocities] = np.eye(n + 1)
    A[velocities, positions] = np.linalg.solve(M, K)
    A[velocities, velocities] = np.linalg.solve(M, N)
    B = np.zeros(nx)
    B[velocities] = force_column
    if model.force_disturbance:
        A[velocities, 2 * n + 2] = force_column
    return ModalModel(plant=plant, formulation=model.formulation, shapes=shapes,
                      disturbance=model.force_disturbance, tip_bias=model.tip_bias,
                      natural_frequencies=lam,
                      tip_values=tip, modal_masses=m_modal, M=M, K=K, N=N, A=A, B=B)

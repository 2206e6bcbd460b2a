"""Finite-element truth plant of the translational flexible-link manipulator.

The arm is a slider of mass m_b on a linear guide, driven by a force F, carrying an
Euler–Bernoulli beam clamped on it at x = 0 with a point payload m_t at the free end
x = L. Generalized coordinates are the absolute slider position Z and the beam deflection
w(x, t) *relative to the slider* (absolute position of a beam point Y = Z + w), as in the
paper's eq. 1–5:

* kinetic energy  T = 1/2 m_b Ż² + 1/2 ∫ ρA (Ż + ẇ)² dx + 1/2 m_t (Ż + ẇ(L))²,
* potential energy U = 1/2 ∫ EI (w'')² dx (no gravity),
* virtual work  F δZ − v_c Ż δZ − F_c sign(Ż) δZ − μ_s ∫ ẇ δw dx + P δ(Z + w(L)),

with P an external force on the tip (a hammer blow; 0 unless given), along the guide like
F: it acts on the payload's absolute position, so on both Z and w(L).

w is discretized by ``elements`` equal Hermite cubic elements (nodal DOFs w, w'), with the
consistent mass matrix and node 0 clamped. The DOF vector is
q = [Z, w_1, θ_1, ..., w_ne, θ_ne] and the state s = [q, q̇] (SI: m, rad, m/s, rad/s).

Time stepping
-------------
The forces are held constant over each sample (zero-order hold) and the linear dynamics are
advanced by the exact ZOH discretization ``expm([[A, b], [0, 0]] dt)`` of each input column
b (computed on the diagonally balanced augmented matrix), which is stable and accurate
however stiff the element modes are. Without Coulomb friction (F_c == 0) one step per
sample is a single matrix–vector product with matrices computed once at construction; the
tip input's column is computed when a tip force is first applied, and a step without one
is the drive force's alone (the same arithmetic, bit for bit, as before the tip input).

With Coulomb friction (F_c > 0), sign(Ż) is regularized as tanh(Ż / V_EPS) and the friction
force is treated as an extra input added to F, evaluated explicitly at the start of each
sub-step and held over it. The number of sub-steps per sample is the smallest that meets
both

* F_c dt_sub / (m_eff V_EPS) <= 0.5, with m_eff = 1 / (M⁻¹)_ZZ the slider's instantaneous
  effective mass (at most the total mass, so this is stricter than the rigid-body form):
  the linearized friction then removes at most half of the slider velocity per sub-step;
* ω_max dt_sub <= π, with ω_max the highest undamped natural frequency of the mesh: the
  element modes are not aliased by the sub-step sampling. Without this rule the sampled
  friction feedback slightly undamps an aliased element mode while the slider sticks
  (measured: spectral radius up to 1 + 1e-4 per sub-step).

Together they keep the friction loop linearized about Ż = 0 stable (spectral radius <= 1;
checked over meshes of 4–40 elements, 0.01–10 N and 0.1–1 ms samples). A tip force is an
open-loop input like F: held over every sub-step of its sample (with its ZOH column over
the sub-step), it changes neither rule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.errors import DesignError

__all__ = ["MAX_SUBSTEPS", "V_EPS", "FEPlant", "PlantOutputs", "fe_matrices"]

V_EPS = 1e-4
"""Velocity scale in m/s of the tanh regularization of sign(Ż) in the Coulomb friction."""

_FRICTION_STEP_LIMIT = 0.5

MAX_SUBSTEPS = 10_000
"""Most sub-steps per sample a truth plant takes. The shipped arm needs 119 with 20 elements
and a Coulomb friction up to ~3 N, 3,984 at 100 N, 1,072 with 60 elements; 2,047 N (a
fuzzer's value) would need 81,542, and a 0.3 s scenario then ran for 8 minutes: the plant
is refused instead."""


class PlantOutputs(NamedTuple):
    """Measured quantities of one plant state.

    Attributes
    ----------
    slider_position : float
        Z in m.
    slider_velocity : float
        dZ/dt in m/s.
    deflection : numpy.ndarray
        w(x_l) in m, relative to the slider, at the requested points.
    """

    slider_position: float
    slider_velocity: float
    deflection: np.ndarray


class FEPlant:
    """Hermite finite-element model of the TFLM, stepped with a zero-order-hold force.

    Parameters
    ----------
    plant : PlantConfig
        Physical parameters (SI).
    sample_time : float
        Length in s of one :meth:`step`; the force is held over it.
    elements : int, optional
        Number of beam elements; overrides ``plant.fe_elements``.

    Raises
    ------
    ValueError
        ``sample_time`` is not positive or ``elements`` is below 1.
    """

    def __init__(self, plant: PlantConfig, sample_time: float,
                 elements: int | None = None) -> None:
        ne = plant.fe_elements if elements is None else elements
        if ne < 1:
            raise ValueError(f"elements must be at least 1, got {ne}")
        if not sample_time > 0.0:
            raise ValueError(f"sample_time must be positive, got {sample_time} s")
        self._plant = plant
        self._elements = ne
        self._sample_time = float(sample_time)
        self._h = plant.length / ne
        self._mass, self._stiffness, self._damping = fe_matrices(plant, ne)
        n = self.n_dof
        self._force_input = np.zeros(n)
        self._force_input[0] = 1.0
        self._substeps = self._friction_substeps() if plant.coulomb_friction > 0.0 else 1
        self._phi, self._gamma = self._zoh(sample_time / self._substeps, self._force_input)

    @property
    def n_dof(self) -> int:
        """Number of generalized coordinates, 1 + 2 * elements."""
        return 1 + 2 * self._elements

    @property
    def elements(self) -> int:
        """Number of beam elements."""
        return self._elements

    @property
    def sample_time(self) -> float:
        """Length of one :meth:`step` in s."""
        return self._sample_time

    @property
    def substeps(self) -> int:
        """Sub-steps per sample: 1 without Coulomb friction, else by the module-doc rules."""
        return self._substeps

    @property
    def mass_matrix(self) -> np.ndarray:
        """Mass matrix M, (n_dof, n_dof), in kg (kg m, kg m² for the rotation DOFs)."""
        return self._mass.copy()

    @property
    def stiffness_matrix(self) -> np.ndarray:
        """Stiffness matrix K, (n_dof, n_dof), in N/m; zero row and column for Z."""
        return self._stiffness.copy()

    @property
    def damping_matrix(self) -> np.ndarray:
        """Viscous damping matrix, (n_dof, n_dof), in N s/m: v_c on Z, μ_s/(ρA) M_beam on w."""
        return self._damping.copy()

    def initial_state(self, slider_position: float) -> np.ndarray:
        """State at rest and undeformed with Z = ``slider_position`` (m); shape (2 n_dof,)."""
        state = np.zeros(2 * self.n_dof)
        state[0] = slider_position
        return state

    def step(self, state: np.ndarray, force: float, tip_force: float = 0.0) -> np.ndarray:
        """Advance ``state`` by one sample time with the forces held.

        Parameters
        ----------
        state : numpy.ndarray
            s = [q, q̇], shape (2 n_dof,).
        force : float
            Drive force F on the slider in N.
        tip_force : float, optional
            External force P on the tip (payload) in N, along the guide (module doc);
            0: the drive force alone, computed exactly as without this input.

        Returns
        -------
        numpy.ndarray
            The state one sample later (a new array).
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (2 * self.n_dof,):
            raise ValueError(f"state must have shape ({2 * self.n_dof},), got {state.shape}")
        if self._plant.coulomb_friction == 0.0:
            return self._advance(state, force, tip_force)
        slider_velocity = self.n_dof
        for _ in range(self._substeps):
            friction = self._plant.coulomb_friction * math.tanh(state[slider_velocity] / V_EPS)
            state = self._advance(state, force - friction, tip_force)
        return state

    def _advance(self, state: np.ndarray, force: float, tip_force: float) -> np.ndarray:
        """One (sub-)step Φ s + Γ F, plus Γ_P P only when a tip force acts."""
        advanced = self._phi @ state + self._gamma * force
        if tip_force:
            advanced += self._tip_gamma * tip_force
        return advanced

    @cached_property
    def _tip_gamma(self) -> np.ndarray:
        """ZOH column of the tip force over one (sub-)step: the generalized force of P is
        on Z and on w(L) (δ(Z + w(L)))."""
        tip_input = np.zeros(self.n_dof)
        tip_input[0] = tip_input[self.n_dof - 2] = 1.0
        return self._zoh(self._sample_time / self._substeps, tip_input)[1]

    def deflection_row(self, x: float | Sequence[float]) -> np.ndarray:
        """Rows mapping q to the relative deflection w(x) by Hermite interpolation.

        Parameters
        ----------
        x : float or sequence of float
            Positions along the beam in m, measured from the clamp, 0 <= x <= L.

        Returns
        -------
        numpy.ndarray
            Shape (len(x), n_dof) (one row for a scalar); w(x) = row @ q in m, exact at
            the nodes. The Z column is zero (w is relative to the slider).

        Raises
        ------
        ValueError
            A position lies outside [0, L].
        """
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        if xs.ndim != 1:
            raise ValueError(f"positions must be a scalar or a 1-D sequence, got shape {xs.shape}")
        outside = (xs < 0.0) | (xs > self._plant.length) | ~np.isfinite(xs)
        if outside.any():
            raise ValueError(f"position {xs[outside][0]} m is outside the beam "
                             f"[0, {self._plant.length}] m")
        rows = np.zeros((xs.size, self.n_dof))
        for i, xi in enumerate(xs):
            element = min(int(xi // self._h), self._elements - 1)
            shape = _hermite(xi / self._h - element, self._h)
            for local, dof in enumerate(_element_dofs(element)):
                if dof >= 0:
                    rows[i, dof] = shape[local]
        return rows

    def outputs(self, state: np.ndarray, points: float | Sequence[float]) -> PlantOutputs:
        """Slider position (m), slider velocity (m/s) and relative deflection at ``points``.

        ``points`` are positions x in m (see :meth:`deflection_row`); the deflection is an
        array of len(points) values in m.
        """
        state = np.asarray(state, dtype=float)
        q = state[: self.n_dof]
        return PlantOutputs(float(state[0]), float(state[self.n_dof]),
                            self.deflection_row(points) @ q)

    def natural_frequencies_hz(self, count: int = 3, slider_locked: bool = False) -> np.ndarray:
        """Lowest undamped flexible natural frequencies in Hz (K v = ω² M v).

        Parameters
        ----------
        count : int
            How many frequencies, ascending.
        slider_locked : bool
            Remove the Z DOF (beam clamped to ground). Otherwise the slider is free and its
            zero-frequency rigid-body mode is excluded.

        Raises
        ------
        ValueError
            ``count`` is not between 1 and the number of flexible modes (2 * elements).
        """
        flexible = 2 * self._elements
        if not 1 <= count <= flexible:
            raise ValueError(f"count must be 1..{flexible}, got {count}")
        keep = slice(1, None) if slider_locked else slice(None)
        eigenvalues = scipy.linalg.eigh(self._stiffness[keep, keep], self._mass[keep, keep],
                                        eigvals_only=True)
        flexible_eigenvalues = eigenvalues if slider_locked else eigenvalues[1:]
        return np.sqrt(np.clip(flexible_eigenvalues[:count], 0.0, None)) / (2.0 * np.pi)

    def simulate(self, forces: np.ndarray, slider_position0: float) -> np.ndarray:
        """Open-loop run from rest with Z = ``slider_position0`` (m).

        Parameters
        ----------
        forces : numpy.ndarray
            Drive force in N for each sample, shape (N,).

        Returns
        -------
        numpy.ndarray
            States, shape (N + 1, 2 n_dof); row k is the state at time k * sample_time.
        """
        forces = np.asarray(forces, dtype=float).ravel()
        states = np.empty((forces.size + 1, 2 * self.n_dof))
        states[0] = self.initial_state(slider_position0)
        for k, force in enumerate(forces):
            states[k + 1] = self.step(states[k], force)
        return states

    def _friction_substeps(self) -> int:
        """Sub-steps per sample meeting the friction-gain and no-aliasing rules (module doc).

        Raises
        ------
        DesignError
            More than :data:`MAX_SUBSTEPS` would be needed (a Coulomb friction or a
            stiffness far beyond the arm's scale).
        """
        effective_mass = 1.0 / np.linalg.solve(self._mass, self._force_input)[0]
        friction = self._plant.coulomb_friction
        omega_max = math.sqrt(scipy.linalg.eigh(self._stiffness, self._mass, eigvals_only=True,
                                                subset_by_index=[self.n_dof - 1,
                                                                 self.n_dof - 1])[0])
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            gain_limit = _FRICTION_STEP_LIMIT * effective_mass * V_EPS / friction
            by_gain = self._sample_time / gain_limit
        by_aliasing = omega_max * self._sample_time / math.pi
        if not by_gain <= MAX_SUBSTEPS:                      # also NaN and inf
            largest = (MAX_SUBSTEPS * _FRICTION_STEP_LIMIT * effective_mass * V_EPS
                       / self._sample_time)
            raise DesignError(f"the truth plant's Coulomb friction {friction:g} N needs more "
                              f"sub-steps per sample than the {MAX_SUBSTEPS} allowed; a "
                              f"friction up to {largest:.3g} N is allowed "
                              "(tflm_codegen.model.fe_plant)")
        if not by_aliasing <= MAX_SUBSTEPS:
            raise DesignError(f"the truth plant's highest element mode "
                              f"({omega_max / (2 * math.pi):.3g} Hz) needs more sub-steps per "
                              f"sample with Coulomb friction than the {MAX_SUBSTEPS} allowed; "
                              "fewer fe_elements or an arm of physical scale are allowed "
                              "(tflm_codegen.model.fe_plant)")
        return max(1, math.ceil(by_gain), math.ceil(by_aliasing))

    def _zoh(self, dt: float, generalized_force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH transition matrix and input column over ``dt`` seconds of the input
        whose generalized force (per N) is ``generalized_force`` (n_dof,)."""
        n = self.n_dof
        solved = np.linalg.solve(self._mass,
                                 np.column_stack([self._stiffness, self._damping,
                                                  generalized_force]))
        augmented = np.zeros((2 * n + 1, 2 * n + 1))
        augmented[:n, n:2 * n] = np.eye(n)
        augmented[n:2 * n, :n] = -solved[:, :n]
        augmented[n:2 * n, n:2 * n] = -solved[:, n:2 * n]
        augmented[n:2 * n, 2 * n] = solved[:, 2 * n]
        # A diagonal power-of-two similarity (exact in floating point) evens out the row and
        # column norms of the stiff augmented matrix; the exponential of the balanced matrix
        # is markedly more accurate (10 s undamped: energy 3e-10 vs 2e-8, momentum 2e-11 vs
        # 2e-8 relative).
        balanced, similarity = scipy.linalg.matrix_balance(augmented * dt, permute=False)
        scale = np.diag(similarity)
        discrete = scipy.linalg.expm(balanced) * scale[:, None] / scale[None, :]
        return discrete[:2 * n, :2 * n], discrete[:2 * n, 2 * n].copy()


def _hermite(xi: float, h: float) -> np.ndarray:
    """Hermite cubic shape functions at local coordinate xi in [0, 1] of an element of length h."""
    return np.array([1.0 - 3.0 * xi**2 + 2.0 * xi**3,
                     h * (xi - 2.0 * xi**2 + xi**3),
                     3.0 * xi**2 - 2.0 * xi**3,
                     h * (xi**3 - xi**2)])


def _element_dofs(element: int) -> tuple[int, int, int, int]:
    """Global DOF indices [w_i, θ_i, w_j, θ_j] of ``element``; -1 marks a clamped DOF."""
    left = 2 * element - 1 if element > 0 else -1
    return (left, left + 1 if element > 0 else -1, 2 * element + 1, 2 * element + 2)


def fe_matrices(plant: PlantConfig, ne: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global mass (kg), stiffness (N/m) and damping (N s/m) matrices of ``ne`` elements over
    q = [Z, w_1, θ_1, ..., w_ne, θ_ne] (node ne is the tip: w(L) = q[-2])."""
    h = plant.length / ne
    rho_a = plant.mass_per_length
    mass_e = rho_a * h / 420.0 * np.array([
        [156.0, 22.0 * h, 54.0, -13.0 * h],
        [22.0 * h, 4.0 * h**2, 13.0 * h, -3.0 * h**2],
        [54.0, 13.0 * h, 156.0, -22.0 * h],
        [-13.0 * h, -3.0 * h**2, -22.0 * h, 4.0 * h**2],
    ])
    stiffness_e = plant.bending_stiffness / h**3 * np.array([
        [12.0, 6.0 * h, -12.0, 6.0 * h],
        [6.0 * h, 4.0 * h**2, -6.0 * h, 2.0 * h**2],
        [-12.0, -6.0 * h, 12.0, -6.0 * h],
        [6.0 * h, 2.0 * h**2, -6.0 * h, 4.0 * h**2],
    ])
    coupling_e = rho_a * np.array([h / 2.0, h**2 / 12.0, h / 2.0, -(h**2) / 12.0])
    n = 1 + 2 * ne
    beam_mass = np.zeros((n, n))
    stiffness = np.zeros((n, n))
    coupling = np.zeros(n)
    for element in range(ne):
        # the DOFs of _element_dofs(element) are contiguous, those of the clamp left out:
        # slices (an index grid per element cost 14 µs, most of a model of the identify fit)
        local = slice(2, 4) if element == 0 else slice(0, 4)
        first = 2 * element - 1 + local.start
        span = slice(first, first + 4 - local.start)
        beam_mass[span, span] += mass_e[local, local]
        stiffness[span, span] += stiffness_e[local, local]
        coupling[span] += coupling_e[local]
    tip = np.zeros(n)
    tip[0] = 1.0
    tip[n - 2] = 1.0
    mass = beam_mass + plant.payload_mass * np.outer(tip, tip)
    mass[0, 1:] += coupling[1:]
    mass[1:, 0] += coupling[1:]
    mass[0, 0] += plant.slider_mass + rho_a * plant.length
    damping = plant.structural_damping / rho_a * beam_mass
    damping[0, 0] = plant.guide_friction
    return mass, stiffness, damping

"""Modal data of the free-free launcher: omega_i, phi_i(x), sigma_i(x) (Eqs. [4]-[14]).

Modes solve (K - omega^2 M) U = 0 (Eq. [5]) and are mass-normalised, Phi^T M Phi = I, so the
modal mass of Eq. [8] is 1 kg m^0 and Eq. [12] reads eta_i'' + 2 zeta_i omega_i eta_i' +
omega_i^2 eta_i = Q_i with Q_i = Phi_i^T F. The two zero-frequency rigid-body modes are
removed; what remains are elastic modes, classified as bending or slosh.

Departure from the printed text: Eq. [14] writes phi_d = -sum sigma_i eta_i with
sigma_i = -dphi_i/dx, which is +dw/dx; with Z positive down and theta nose-up (Fig. 3) the
rotation of the deflected axis about +Y is -dw/dx = +sum sigma_i eta_i, the form Eq. [53]
uses for the gyro. This module uses the latter everywhere (``sigma`` below).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from flexlaunch_env.model.beam import BeamModel, build_beam
from flexlaunch_env.model.layout import FloatArray
from flexlaunch_env.model.slosh import tank_analogues
from flexlaunch_env.model.vehicle import Vehicle

SLOSHING_MODELS: tuple[str, ...] = ("none", "paper", "mechanical")


@dataclass(frozen=True)
class ModalData:
    """Elastic modes of the beam model, ascending in frequency.

    ``shapes`` has shape (n_dof, n_modes); ``omega_rad_s``, ``damping_ratio`` and ``kinds``
    have one entry per mode. Mode shapes are mass-normalised DOF vectors of ``beam``.
    """

    beam: BeamModel
    omega_rad_s: FloatArray
    shapes: FloatArray
    damping_ratio: FloatArray
    kinds: tuple[str, ...]
    sloshing: str

    @property
    def n_modes(self) -> int:
        return int(self.omega_rad_s.size)

    @property
    def n_slosh_modes(self) -> int:
        return self.kinds.count("slosh")

    @property
    def n_bending_modes(self) -> int:
        return self.kinds.count("bending")

    @property
    def labels(self) -> tuple[str, ...]:
        counters = {"slosh": 0, "bending": 0}
        labels = []
        for kind in self.kinds:
            counters[kind] += 1
            labels.append(f"{kind}_{counters[kind]}")
        return tuple(labels)

    def _beam_shapes(self) -> FloatArray:
        return self.shapes[: self.beam.n_beam_dof, :]

    def phi(self, x_m: FloatArray | float) -> FloatArray:
        """Translation phi_i(x) along +Z, shape (n_x, n_modes) (Eq. [1])."""
        return self.beam.interpolate(x_m).displacement @ self._beam_shapes()

    def sigma(self, x_m: FloatArray | float) -> FloatArray:
        """Rotation of the cross-section about +Y per unit eta, shape (n_x, n_modes) (Eq. [14]).

        This is what a gyro on a ring frame, the engine's thrust frame and a torque see.
        It equals -dphi/dx of the centreline when shear strain is zero (Euler-Bernoulli).
        """
        return -(self.beam.interpolate(x_m).rotation @ self._beam_shapes())

    def axis_rotation(self, x_m: FloatArray | float) -> FloatArray:
        """-dphi_i/dx of the deflected centreline, shape (n_x, n_modes): the local incidence the flow sees."""
        return -(self.beam.interpolate(x_m).slope @ self._beam_shapes())

    def rotation_gradient(self, x_m: FloatArray | float) -> FloatArray:
        """d psi_i / dx, shape (n_x, n_modes); bending moment = EI(x) d psi / dx times eta."""
        return self.beam.interpolate(x_m).rotation_gradient @ self._beam_shapes()

    def select(self, n_bending_modes: int) -> ModalData:
        """All slosh modes plus the lowest ``n_bending_modes`` bending modes."""
        if not 0 <= n_bending_modes <= self.n_bending_modes:
            raise ValueError(f"n_bending_modes = {n_bending_modes}: the model has {self.n_bending_modes} bending modes")
        bending_seen = 0
        keep = []
        for index, kind in enumerate(self.kinds):
            if kind == "bending":
                bending_seen += 1
                if bending_seen > n_bending_modes:
                    continue
            keep.append(index)
        return replace(
            self,
            omega_rad_s=self.omega_rad_s[keep],
            shapes=self.shapes[:, keep],
            damping_ratio=self.damping_ratio[keep],
            kinds=tuple(self.kinds[i] for i in keep),
        )

    def with_structural_damping(self, damping_ratio: float) -> ModalData:
        """Same modes with every bending mode's zeta_s replaced (slosh modes keep theirs)."""
        if not 0.0 <= damping_ratio < 1.0:
            raise ValueError(f"structural damping ratio must lie in [0, 1), got {damping_ratio}")
        zeta = np.where(np.array(self.kinds) == "bending", damping_ratio, self.damping_ratio)
        return replace(self, damping_ratio=zeta)


def solve_modes(beam: BeamModel) -> tuple[FloatArray, FloatArray]:
    """Elastic eigenpairs of (K, M) (Eq. [5]), ascending, mass-normalised.

    The eigenproblem is solved in the subspace M-orthogonal to the exact rigid-body modes
    (translation and rotation), so elastic modes carry no net momentum to round-off.
    Returns (omega (n_modes,), shapes (n_dof, n_modes)).
    """
    basis = _elastic_basis(beam)
    eigenvalues, reduced = scipy.linalg.eigh(basis.T @ beam.stiffness_matrix @ basis, basis.T @ beam.mass_matrix @ basis)
    if eigenvalues[0] <= 0.0:
        raise ValueError(f"non-positive elastic eigenvalue {eigenvalues[0]:.3g}: the structure has a mechanism")
    omega = np.sqrt(eigenvalues)
    shapes = basis @ reduced
    nose_translation = shapes[beam.n_beam_dof - 2, :]
    largest = shapes[np.argmax(np.abs(shapes[: beam.n_beam_dof : 2, :]), axis=0) * 2, np.arange(shapes.shape[1])]
    reference = np.where(np.abs(nose_translation) > 1e-3 * np.abs(largest), nose_translation, largest)
    return omega, shapes * np.sign(reference)


def _elastic_basis(beam: BeamModel) -> FloatArray:
    """An orthonormal basis of the DOFs M-orthogonal to the rigid-body modes (``solve_modes``)."""
    rigid = np.column_stack([beam.rigid_translation(), beam.rigid_linear_field(0.0)])
    strain = np.abs(rigid.T @ beam.stiffness_matrix @ rigid).max()
    if strain > 1e-9 * np.abs(beam.stiffness_matrix).max():
        raise ValueError("the stiffness matrix strains the rigid-body modes: the beam is not free-free")
    return scipy.linalg.null_space((beam.mass_matrix @ rigid).T)


def lowest_elastic_frequency(beam: BeamModel) -> float:
    """The lowest elastic omega (rad/s) of ``solve_modes``, from that one eigenvalue alone
    (a fraction of the full solve's cost; equal to it to round-off)."""
    basis = _elastic_basis(beam)
    (eigenvalue,) = scipy.linalg.eigh(
        basis.T @ beam.stiffness_matrix @ basis, basis.T @ beam.mass_matrix @ basis, eigvals_only=True, subset_by_index=[0, 0]
    )
    return float(np.sqrt(eigenvalue))


def compute_modes(vehicle: Vehicle, sloshing: str = "none", shear_deformation: bool = True) -> ModalData:
    """All elastic modes of the launcher with the chosen sloshing model (Section III).

    Sloshing adds one low mode per sloshing tank; the lowest that many elastic modes are
    labelled ``slosh`` (checked to lie below the first bending mode of the model without
    sloshing), the rest ``bending``.
    """
    if sloshing not in SLOSHING_MODELS:
        raise ValueError(f"sloshing = {sloshing!r}; choose one of {SLOSHING_MODELS}")
    zeta_s = vehicle.structural_damping_ratio
    n_slosh = 0 if sloshing == "none" else len(vehicle.sloshing_propellants)
    if sloshing == "mechanical":
        rigid_beam = build_beam(vehicle, shear_deformation=shear_deformation)
        springs = tuple(tank.spring_mass() for tank in tank_analogues(vehicle, rigid_beam.total_mass_kg))
        beam = build_beam(vehicle, spring_masses=springs, shear_deformation=shear_deformation)
        omega, shapes = solve_modes(beam)
        slosh_dofs = slice(beam.n_beam_dof, beam.n_dof)
        # Kinetic-energy fraction of each mass-normalised mode carried by the slosh masses.
        slosh_energy = np.einsum("dm,de,em->m", shapes[slosh_dofs], beam.mass_matrix[slosh_dofs, slosh_dofs], shapes[slosh_dofs])
        zeta = zeta_s * (1.0 - slosh_energy) + vehicle.mechanical_slosh_damping_ratio * slosh_energy
    else:
        factor = vehicle.paper_slosh_stiffness_factor if sloshing == "paper" else 1.0
        beam = build_beam(vehicle, stiffness_factor_in_liquid=factor, shear_deformation=shear_deformation)
        omega, shapes = solve_modes(beam)
        zeta = np.full(omega.size, zeta_s)
    if n_slosh:
        first_dry_bending = lowest_elastic_frequency(build_beam(vehicle, shear_deformation=shear_deformation))
        if omega[n_slosh - 1] >= first_dry_bending:
            raise ValueError(
                f"sloshing model {sloshing!r}: slosh mode {omega[n_slosh - 1]:.1f} rad/s is not below the first "
                f"bending mode ({first_dry_bending:.1f} rad/s); slosh and bending modes cannot be told apart"
            )
    kinds = ("slosh",) * n_slosh + ("bending",) * (omega.size - n_slosh)
    assert shapes.shape == (beam.n_dof, omega.size)
    return ModalData(
        beam=beam, omega_rad_s=omega, shapes=shapes, damping_ratio=np.asarray(zeta, dtype=float), kinds=kinds, sloshing=sloshing
    )

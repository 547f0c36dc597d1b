"""Loads and structural health computed from the state (no gymnasium).

- deflection u_d(x) = sum phi_i(x) eta_i over the bending modes at the beam nodes (Eq. [13]);
  slosh modes are left out, as in Fig. 12 ("the sloshing modes behave more or less like
  rigid-body modes"): with the spring-mass model their beam component is the structure's
  rigid counter-motion to the moving liquid, not deformation;
- bending moment M(x) = EI(x) dpsi/dx at element midpoints, from the modal rotation gradient;
- structural limit: the bending moment at which the outer fibre of the thin-walled section
  yields, M_yield(x) = sigma_yield pi r^2 t(x) (section modulus of a thin tube, Table 2
  yield stresses). This counts the perturbation bending moment only: the steady axial stress
  from thrust and drag is not in the linear model, so the limit is optimistic;
- engine actuation moment M_e = I_e eps_ddot (Section VI, Fig. 11);
- qbar * alpha, with alpha the aerodynamic angle of attack including turbulence.

Peak stations. The peaks max_x |u(x)| and max_x |M(x)| / M_yield(x) are maxima of |c_k . eta|
over the stations' columns c_k, a support function of the points {+c_k, -c_k}: for every
eta it is attained at a vertex of their convex hull. ``peak_stations`` keeps the vertices
(and anything within round-off of the hull's boundary), so the compiled step evaluates the
peaks at 15 + 17 stations instead of 43 + 42 (default vehicle) with the same result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from flexlaunch_env.model.layout import ALPHA, EPS_DDOT, FloatArray
from flexlaunch_env.model.statespace import LinearModel


@dataclass(frozen=True)
class LoadModel:
    """Map from the modal coordinates eta to loads at stations.

    ``stacked`` (n_modes, n_nodes + n_elements) gives, per column, the deflection u(x_node)
    in m, then the bending moment at each element midpoint divided by its yield moment
    (the load fraction). Loads depend on eta alone, so the product skips every other state.
    """

    x_deflection_m: FloatArray
    x_moment_m: FloatArray
    stacked: FloatArray
    eta_columns: NDArray[np.int64]  # the state's modal displacement columns
    yield_moment_n_m: FloatArray
    engine_inertia_kg_m2: float
    dynamic_pressure_pa: float
    deflection_peak_stations: np.ndarray  # columns of ``stacked`` that can hold the peak deflection
    moment_peak_stations: np.ndarray  # columns of ``stacked`` that can hold the peak load fraction

    @classmethod
    def for_model(cls, model: LinearModel) -> LoadModel:
        beam = model.modes.beam
        x_nodes = beam.x_nodes_m
        midpoints = 0.5 * (x_nodes[:-1] + x_nodes[1:])
        vehicle = model.vehicle
        radius = vehicle.shell_radius_m
        yield_moment = np.array(
            [
                vehicle.section_at(x).material.yield_stress_pa * math.pi * radius**2 * vehicle.section_at(x).wall_thickness_m
                for x in midpoints
            ]
        )
        eta_columns = np.arange(model.modal_slice.start + 1, model.modal_slice.stop, 2)
        bending = np.array([kind == "bending" for kind in model.modes.kinds], dtype=float)
        deflection = model.deflection_matrix(x_nodes)[:, eta_columns] * bending
        fraction = model.bending_moment_matrix(midpoints)[:, eta_columns] / yield_moment[:, None]
        n_nodes = x_nodes.size
        return cls(
            x_deflection_m=x_nodes,
            x_moment_m=midpoints,
            stacked=np.vstack([deflection, fraction]).T.copy(),
            eta_columns=eta_columns,
            yield_moment_n_m=yield_moment,
            engine_inertia_kg_m2=vehicle.engine.swivel_inertia_kg_m2,
            dynamic_pressure_pa=vehicle.flight.dynamic_pressure_pa,
            deflection_peak_stations=peak_stations(deflection.T),
            moment_peak_stations=n_nodes + peak_stations(fraction.T),
        )

    def state_matrix(self, n_states: int) -> FloatArray:
        """``stacked`` on the full state: (n_nodes + n_elements, n_states)."""
        matrix = np.zeros((self.stacked.shape[1], n_states))
        matrix[:, self.eta_columns] = self.stacked.T
        return matrix

    def deflection_m(self, x: FloatArray) -> FloatArray:
        """u(x_node) per env, shape (n_env, n_nodes) (Eq. [13])."""
        return x[:, self.eta_columns] @ self.stacked[:, : self.x_deflection_m.size]

    def bending_moment_n_m(self, x: FloatArray) -> FloatArray:
        """M(x_mid) per env, shape (n_env, n_elements)."""
        return (x[:, self.eta_columns] @ self.stacked[:, self.x_deflection_m.size :]) * self.yield_moment_n_m

    def evaluate(
        self, x: FloatArray, alpha_turb_rad: FloatArray, stacked_values: FloatArray | None = None
    ) -> dict[str, FloatArray]:
        """Per-env loads for states x (n_env, n_states); each value has shape (n_env,).

        ``stacked_values`` = x @ state_matrix().T when the caller has it already.
        """
        n_nodes = self.x_deflection_m.size
        values = x[:, self.eta_columns] @ self.stacked if stacked_values is None else stacked_values
        magnitude = np.abs(values)
        load_fraction = magnitude[:, n_nodes:].max(axis=1)
        return {
            "peak_deflection_m": magnitude[:, :n_nodes].max(axis=1),
            "load_fraction": load_fraction,
            "engine_moment_n_m": self.engine_inertia_kg_m2 * x[:, EPS_DDOT],
            "qbar_alpha_pa_rad": self.dynamic_pressure_pa * (x[:, ALPHA] + alpha_turb_rad),
        }


# A station counts as inside the hull when its every facet inequality holds with this margin,
# relative to the largest column; stations nearer the boundary are kept.
HULL_MARGIN = 1e-9
RANK_TOLERANCE = 1e-13  # singular values below this (relative) are round-off of exact zeros
# Above this many modal dimensions no pruning: at 14 (12 bending modes and 2 slosh) Qhull took
# 186 s and 2.1 GB; up to 8 it takes milliseconds (measured), which covers every preset.
HULL_MAX_RANK = 8


def peak_stations(columns: FloatArray) -> np.ndarray:
    """Indices k of the columns (n_modes, n_stations) at which max_k |columns[:, k] . eta| is
    attained for some eta: the vertices of the convex hull of {+c_k, -c_k} (see the module
    docstring), found by Qhull in the columns' span. The peak over the kept stations equals
    the peak over all, to HULL_MARGIN of the largest column times |eta|."""
    n_modes, n_stations = columns.shape
    norms = np.linalg.norm(columns, axis=0) if n_modes else np.zeros(n_stations)
    scale = float(norms.max(initial=0.0))
    if scale == 0.0:  # rigid vehicle or no deflection: every station reads 0
        return np.zeros(min(n_stations, 1), dtype=np.int64)
    _, singular, basis = np.linalg.svd(columns.T, full_matrices=False)
    rank = int(np.sum(singular > RANK_TOLERANCE * singular[0]))
    points = columns.T @ basis[:rank].T / scale  # (n_stations, rank), in the columns' span
    if rank == 1:  # all stations on one line: the largest |c_k| hold the peak
        return np.flatnonzero(np.abs(points[:, 0]) >= (1.0 - HULL_MARGIN) * np.abs(points[:, 0]).max())
    if rank > HULL_MAX_RANK:  # Qhull's cost grows exponentially with the dimension: keep every station (exact, unpruned)
        return np.arange(n_stations)
    try:
        hull = ConvexHull(np.vstack([points, -points]))
    except QhullError:  # degenerate in a way the rank test missed: keep every station
        return np.arange(n_stations)
    normals, offsets = hull.equations[:, :-1], hull.equations[:, -1]  # unit normals; inside: n . p + d <= 0
    nearest_facet = (points @ normals.T + offsets).max(axis=1)
    return np.flatnonzero(nearest_facet > -HULL_MARGIN)

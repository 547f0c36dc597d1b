"""Peak stations (loads.peak_stations): the compiled step evaluates the peak deflection and
load fraction at the hull vertices only, so dropping a station must never change a peak."""

from __future__ import annotations

import numpy as np
import pytest

from flexlaunch_env.sim.core import LauncherCore, make_config
from flexlaunch_env.sim.loads import peak_stations
from flexlaunch_env.sim.plant import peak_station_columns


def test_polygon_vertices_are_kept_and_interior_points_dropped():
    """A regular hexagon's corners are the only stations at which max |c . eta| can occur;
    points strictly inside it (including the origin) are dropped."""
    angles = np.arange(6) * np.pi / 3
    corners = np.stack([np.cos(angles), np.sin(angles)])
    inside = np.array([[0.0, 0.3, -0.2, 0.1], [0.0, 0.2, 0.4, -0.5]])
    columns = np.hstack([inside[:, :2], corners, inside[:, 2:]])
    assert peak_stations(columns).tolist() == [2, 3, 4, 5, 6, 7]


def test_boundary_points_are_kept_interior_points_dropped():
    """The hull of {+c, -c} here is the square |x| + |y| <= 1: (0.5, 0.5) lies on its edge, so
    it can tie the peak and is kept (the margin errs towards keeping); (0.4, 0.4) lies inside."""
    columns = np.array([[1.0, -1.0, 0.0, 0.5, 0.4], [0.0, 0.0, 1.0, 0.5, 0.4]])
    assert peak_stations(columns).tolist() == [0, 1, 2, 3]


def test_degenerate_columns():
    """Collinear columns keep the longest; all-zero or no modes keep one station (peak 0)."""
    line = np.outer([1.0, -2.0, 0.5], [0.5, 1.0, -3.0, 2.0])  # rank 1: station 2 is longest
    assert peak_stations(line).tolist() == [2]
    assert peak_stations(np.zeros((3, 5))).tolist() == [0]
    assert peak_stations(np.zeros((0, 5))).tolist() == [0]


@pytest.mark.parametrize("preset", [None, "fig10", "fig14"])
def test_peaks_over_kept_stations_equal_peaks_over_all(preset: str | None):
    """200,000 modal states with heavy-tailed components: the peak deflection and the peak
    load fraction over the kept stations equal those over all stations, bit for bit."""
    loads = LauncherCore(make_config(preset), 1).loads
    n_nodes = loads.x_deflection_m.size
    rng = np.random.default_rng(3)
    eta = rng.standard_normal((200_000, loads.stacked.shape[0])) * rng.lognormal(0.0, 3.0, (200_000, loads.stacked.shape[0]))
    values = np.abs(eta @ loads.stacked)
    for every, kept in [
        (np.arange(n_nodes), loads.deflection_peak_stations),
        (np.arange(n_nodes, loads.stacked.shape[1]), loads.moment_peak_stations),
    ]:
        assert kept.size < every.size / 2
        np.testing.assert_array_equal(values[:, kept].max(axis=1), values[:, every].max(axis=1))


def test_pool_columns_are_padded_with_repeats():
    """A dispersion pool's members keep different stations; each list is padded to the
    longest by repeating its last station, deflection columns first."""
    core = LauncherCore(make_config(dispersion=1.0, dispersion_pool=6), 1)
    columns, n_deflection = peak_station_columns([member.loads for member in core.members])
    for member, row in zip(core.members, columns, strict=True):
        deflection, moment = row[:n_deflection], row[n_deflection:]
        assert set(deflection.tolist()) == set(member.loads.deflection_peak_stations.tolist())
        assert set(moment.tolist()) == set(member.loads.moment_peak_stations.tolist())


def test_many_modes_keep_every_station_instead_of_a_hull():
    """Protects building models with many modes (issue #16: 12 bending modes took 186 s and
    2.1 GB in Qhull, 16 never finished): above HULL_MAX_RANK modal dimensions every station is
    kept, so the peak is the exact maximum without pruning, and the env builds in seconds."""
    from flexlaunch_env.env import FlexLaunchVectorEnv
    from flexlaunch_env.sim.loads import HULL_MAX_RANK, peak_stations

    rng = np.random.default_rng(0)
    columns = rng.normal(size=(HULL_MAX_RANK + 1, 40))
    assert peak_stations(columns).tolist() == list(range(40))
    env = FlexLaunchVectorEnv(num_envs=2, n_bending_modes=12, turbulence="severe")
    env.reset(seed=1)
    for _ in range(50):
        _, _, _, _, info = env.step(np.full(2, 0.3))
    loads = env.core.members[0].loads
    every = np.abs(env.core.x[:, loads.eta_columns] @ loads.stacked)
    n_nodes = loads.x_deflection_m.size
    assert np.allclose(info["peak_deflection_m"], every[:, :n_nodes].max(axis=1), rtol=1e-12, atol=0.0)

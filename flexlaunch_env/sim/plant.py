"""The plant of a batch: its dispersion pool of member models, each discretised with its loads.

Member 0 is the nominal vehicle; with ``dispersion > 0`` the pool adds ``dispersion_pool - 1``
vehicles drawn from ``DISPERSION_RANGES`` and each reset picks one. Each member carries its
linear model (``model.statespace``), the exact discretisation with actuator limits
(``simulator.DiscreteLauncher``) and its load model (``loads.LoadModel``). No gymnasium.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from flexlaunch_env.model.layout import FloatArray
from flexlaunch_env.model.statespace import LinearModel, ModelConfig, build_linear_model
from flexlaunch_env.model.vehicle import Vehicle
from flexlaunch_env.sim.config import PlantConfig
from flexlaunch_env.sim.loads import LoadModel
from flexlaunch_env.sim.simulator import ActuatorLimits, DiscreteLauncher

# Relative half-widths of the model dispersions at dispersion = 1 (uniform draws). Bending
# stiffness enters through Young's moduli (frequencies move by about half the percentage).
DISPERSION_RANGES = {
    "dynamic_pressure": 0.20,
    "thrust": 0.10,
    "normal_force_slope": 0.10,
    "pitch_moment_slope": 0.20,
    "youngs_modulus": 0.20,
    "servo_natural_frequency": 0.10,
    "structural_damping_log2": 1.0,  # zeta_s times 2^U(-1, 1)
}


def dispersed_vehicle(vehicle: Vehicle, scale: float, rng: np.random.Generator) -> Vehicle:
    """A copy of ``vehicle`` with flight-point, aerodynamic, structural and servo dispersions."""

    def factor(key: str) -> float:
        return 1.0 + scale * DISPERSION_RANGES[key] * rng.uniform(-1.0, 1.0)

    flight = replace(
        vehicle.flight,
        dynamic_pressure_pa=vehicle.flight.dynamic_pressure_pa * factor("dynamic_pressure"),
        thrust_n=vehicle.flight.thrust_n * factor("thrust"),
    )
    aero = replace(
        vehicle.aero,
        normal_force_slope_per_rad=vehicle.aero.normal_force_slope_per_rad * factor("normal_force_slope"),
        pitch_moment_slope_per_rad=vehicle.aero.pitch_moment_slope_per_rad * factor("pitch_moment_slope"),
    )
    stiffness = factor("youngs_modulus")
    materials = {
        section.material.name: replace(section.material, youngs_modulus_pa=section.material.youngs_modulus_pa * stiffness)
        for section in vehicle.sections
    }
    sections = tuple(replace(section, material=materials[section.material.name]) for section in vehicle.sections)
    tanks = {section.name: section for section in sections}
    propellants = tuple(replace(p, tank=tanks[p.tank.name]) for p in vehicle.propellants)
    servo_omega = vehicle.engine.servo_natural_frequency_rad_s * factor("servo_natural_frequency")
    engine = replace(vehicle.engine, servo_natural_frequency_rad_s=servo_omega)
    octaves = scale * DISPERSION_RANGES["structural_damping_log2"] * rng.uniform(-1.0, 1.0)
    return replace(
        vehicle,
        flight=flight,
        aero=aero,
        sections=sections,
        propellants=propellants,
        engine=engine,
        structural_damping_ratio=vehicle.structural_damping_ratio * 2.0**octaves,
    )


@dataclass(frozen=True)
class Member:
    """One model of the dispersion pool with its discretisation and loads."""

    model: LinearModel
    simulator: DiscreteLauncher
    loads: LoadModel
    gimbal_rotation: FloatArray  # (n_modes,) section rotation at the gimbal per unit eta (the model's convention)


@functools.lru_cache(maxsize=256)
def build_member(vehicle: Vehicle, model_config: ModelConfig, dt_s: float, limits: ActuatorLimits, substeps: int) -> Member:
    """Model, discretisation and loads of one vehicle; cached, since cores of one scenario
    set (e.g. differing only in turbulence) share them and they are read-only."""
    model = build_linear_model(model_config, vehicle)
    loads = LoadModel.for_model(model)
    outputs = np.vstack([model.C, loads.state_matrix(model.n_states)])
    simulator = DiscreteLauncher(model, dt_s, limits, substeps, outputs)
    sigma_gimbal = model.modes.sigma(vehicle.engine.gimbal_x_m)[0] if model.modes.n_modes else np.zeros(0)
    return Member(model, simulator, loads, model.config.signs.rotation * sigma_gimbal)


def peak_station_columns(loads: Sequence[LoadModel]) -> tuple[np.ndarray, int]:
    """Columns of each member's ``stacked`` the compiled step evaluates: its peak stations
    (``loads.peak_stations``), deflection then moment, each list padded to the longest of
    the pool by repeating its last station (a repeat leaves a maximum unchanged).
    Returns the (n_members, n_columns) indices and the number of deflection columns."""
    n_deflection = max(model.deflection_peak_stations.size for model in loads)
    n_moment = max(model.moment_peak_stations.size for model in loads)

    def padded(stations: np.ndarray, size: int) -> np.ndarray:
        return np.concatenate([stations, np.full(size - stations.size, stations[-1])])

    columns = [
        np.concatenate([padded(model.deflection_peak_stations, n_deflection), padded(model.moment_peak_stations, n_moment)])
        for model in loads
    ]
    return np.stack(columns), n_deflection


def actuator_limits(vehicle: Vehicle, plant: PlantConfig) -> ActuatorLimits:
    """The swivel deflection and rate limits: the options where given, else the vehicle file's."""
    engine = vehicle.engine
    return ActuatorLimits(
        math.radians(plant.max_deflection_deg) if plant.max_deflection_deg is not None else engine.max_deflection_rad,
        math.radians(plant.max_rate_deg_s) if plant.max_rate_deg_s is not None else engine.max_deflection_rate_rad_s,
    )


def build_members(vehicle: Vehicle, plant: PlantConfig, limits: ActuatorLimits) -> list[Member]:
    """Member 0 is the nominal model; with dispersion > 0, pool - 1 dispersed ones follow (drawn
    from one stream seeded by dispersion_seed, or one per seed of dispersion_seeds)."""
    vehicles = [vehicle]
    if plant.dispersion > 0.0 and plant.dispersion_seeds is not None:  # one draw per seed
        vehicles += [dispersed_vehicle(vehicle, plant.dispersion, np.random.default_rng(seed)) for seed in plant.dispersion_seeds]
    elif plant.dispersion > 0.0:
        rng = np.random.default_rng(plant.dispersion_seed)
        vehicles += [dispersed_vehicle(vehicle, plant.dispersion, rng) for _ in range(plant.dispersion_pool - 1)]
    model_config = plant.model_config(vehicle.gyro_x_m)
    return [build_member(member, model_config, plant.dt_s, limits, plant.substeps) for member in vehicles]


__all__ = ["DISPERSION_RANGES", "Member", "actuator_limits", "build_members", "dispersed_vehicle", "peak_station_columns"]

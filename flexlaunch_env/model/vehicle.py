"""Vehicle data: load and validate a launcher description from a TOML file.

The file format is documented by the shipped example, ``data/pacastro_t63.toml``
(Mooij & Gransden 2016, Tables 1-2). Every key carries its unit in its name; degrees are
converted to radians here, once. A missing, unknown or non-physical entry raises
``ValueError`` naming the entry (e.g. ``sections[3].mass_kg``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

DEFAULT_VEHICLE_FILE = "pacastro_t63.toml"
STANDARD_GRAVITY_M_S2 = 9.80665
EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class Material:
    name: str
    yield_stress_pa: float
    youngs_modulus_pa: float
    density_kg_m3: float
    poissons_ratio: float

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poissons_ratio))


@dataclass(frozen=True)
class Section:
    """A thin-walled cylindrical section of the launcher (Table 1)."""

    name: str
    x_start_m: float
    length_m: float
    wall_thickness_m: float
    mass_kg: float
    material: Material

    @property
    def x_end_m(self) -> float:
        return self.x_start_m + self.length_m


@dataclass(frozen=True)
class PointMass:
    name: str
    x_m: float
    mass_kg: float


@dataclass(frozen=True)
class Propellant:
    """Liquid filling ``tank`` from its aft end up to the free surface (Section III)."""

    name: str
    tank: Section
    mass_kg: float
    free_surface_x_m: float
    sloshes: bool

    @property
    def x_bottom_m(self) -> float:
        return self.tank.x_start_m

    @property
    def depth_m(self) -> float:
        return self.free_surface_x_m - self.tank.x_start_m

    @property
    def is_partially_filled(self) -> bool:
        return self.free_surface_x_m < self.tank.x_end_m


@dataclass(frozen=True)
class FlightCondition:
    velocity_m_s: float
    pitch_angle_rad: float
    mach: float
    altitude_m: float
    dynamic_pressure_pa: float
    thrust_n: float
    axial_force_coefficient: float

    @property
    def gravity_m_s2(self) -> float:
        """Local gravity g_d at the flight altitude (inverse-square law)."""
        return STANDARD_GRAVITY_M_S2 * (EARTH_RADIUS_M / (EARTH_RADIUS_M + self.altitude_m)) ** 2


@dataclass(frozen=True)
class Aerodynamics:
    normal_force_slope_per_rad: float
    pitch_moment_slope_per_rad: float
    pitch_moment_reference_x_m: float
    nose_length_m: float


@dataclass(frozen=True)
class Engine:
    gimbal_x_m: float
    swivel_mass_kg: float
    swivel_inertia_kg_m2: float
    gimbal_to_engine_cm_m: float
    servo_natural_frequency_rad_s: float
    servo_damping_ratio: float
    servo_gain: float
    max_deflection_rad: float
    max_deflection_rate_rad_s: float


@dataclass(frozen=True)
class PaperReported:
    """Mass properties the paper reports for its own model (Section III), for comparison."""

    mass_kg: float
    x_cm_m: float
    iyy_kg_m2: float
    thrust_arm_m: float


@dataclass(frozen=True)
class Vehicle:
    name: str
    length_m: float
    reference_area_m2: float
    reference_length_m: float
    sections: tuple[Section, ...]
    point_masses: tuple[PointMass, ...]
    propellants: tuple[Propellant, ...]
    flight: FlightCondition
    aero: Aerodynamics
    engine: Engine
    n_nodes: int
    structural_damping_ratio: float
    paper_slosh_stiffness_factor: float
    mechanical_slosh_damping_ratio: float
    gyro_x_m: float
    paper: PaperReported

    @property
    def sloshing_propellants(self) -> tuple[Propellant, ...]:
        """The propellants marked ``sloshes = true`` in the vehicle file, base to nose."""
        return tuple(p for p in self.propellants if p.sloshes)

    @property
    def sloshing_tanks(self) -> tuple[str, ...]:
        return tuple(p.tank.name for p in self.sloshing_propellants)

    @property
    def shell_radius_m(self) -> float:
        """Radius of the cylindrical shell, from S_ref = pi r^2."""
        return math.sqrt(self.reference_area_m2 / math.pi)

    @property
    def body_length_m(self) -> float:
        """L_b of Eq. [24]: length of the body without the nose."""
        return self.length_m - self.aero.nose_length_m

    def section_at(self, x_m: float) -> Section:
        for section in self.sections:
            if section.x_start_m <= x_m <= section.x_end_m:
                return section
        raise ValueError(f"x = {x_m} m lies on no section of {self.name!r}")


# --------------------------------------------------------------------------------------
# Loading


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Load a vehicle file; ``None`` loads the shipped PacAstro t = 63 s data."""
    if path is None:
        text = resources.files("flexlaunch_env.data").joinpath(DEFAULT_VEHICLE_FILE).read_text()
        source = DEFAULT_VEHICLE_FILE
    else:
        file_path = Path(path)
        if file_path.is_dir():
            raise ValueError(f"vehicle file {str(file_path)!r} is a folder; give a vehicle TOML file")
        if not file_path.is_file():
            raise ValueError(f"vehicle file {str(file_path)!r} does not exist")
        try:
            text = file_path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"vehicle file {str(file_path)!r} is not a text (UTF-8 TOML) file") from None
        source = str(file_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"vehicle file {source!r} is not valid TOML: {error}") from error
    return vehicle_from_dict(data)


_TOP_LEVEL_KEYS = {
    "vehicle",
    "materials",
    "sections",
    "point_masses",
    "propellants",
    "flight",
    "aerodynamics",
    "engine",
    "structure",
    "sloshing",
    "sensors",
    "paper_reported",
}


def vehicle_from_dict(data: dict[str, Any]) -> Vehicle:
    """Build a validated :class:`Vehicle` from the parsed contents of a vehicle file."""
    _reject_unknown(data, _TOP_LEVEL_KEYS, "")
    head = _table(data, "vehicle")
    _reject_unknown(head, {"name", "length_m", "reference_area_m2", "reference_length_m"}, "vehicle")
    materials = _materials(_array(data, "materials"))
    sections = _sections(_array(data, "sections"), materials)
    length_m = _positive(head, "length_m", "vehicle")
    vehicle = Vehicle(
        name=_string(head, "name", "vehicle"),
        length_m=length_m,
        reference_area_m2=_positive(head, "reference_area_m2", "vehicle"),
        reference_length_m=_positive(head, "reference_length_m", "vehicle"),
        sections=sections,
        point_masses=_point_masses(_array(data, "point_masses")),
        propellants=_propellants(_array(data, "propellants"), sections),
        flight=_flight(_table(data, "flight")),
        aero=_aerodynamics(_table(data, "aerodynamics")),
        engine=_engine(_table(data, "engine")),
        n_nodes=_structure_nodes(_table(data, "structure")),
        structural_damping_ratio=_fraction(_table(data, "structure"), "damping_ratio", "structure"),
        paper_slosh_stiffness_factor=_fraction(_table(data, "sloshing"), "paper_stiffness_factor", "sloshing", allow_zero=False),
        mechanical_slosh_damping_ratio=_fraction(_table(data, "sloshing"), "mechanical_damping_ratio", "sloshing"),
        gyro_x_m=_finite(_table(data, "sensors"), "gyro_x_m", "sensors"),
        paper=_paper_reported(_table(data, "paper_reported")),
    )
    if "tanks" in _table(data, "sloshing"):
        raise ValueError("sloshing.tanks is no longer read: mark each sloshing propellant with sloshes = true in [[propellants]]")
    _reject_unknown(_table(data, "sloshing"), {"paper_stiffness_factor", "mechanical_damping_ratio"}, "sloshing")
    _reject_unknown(_table(data, "sensors"), {"gyro_x_m"}, "sensors")
    _check_geometry(vehicle)
    _check_sloshing_tanks(vehicle)
    return vehicle


def _check_sloshing_tanks(vehicle: Vehicle) -> None:
    for index, propellant in enumerate(vehicle.propellants):
        if propellant.sloshes and not propellant.is_partially_filled:
            raise ValueError(
                f"propellants[{index}].sloshes = true but {propellant.name!r} fills its tank {propellant.tank.name!r} "
                "to the top: a full tank has no free surface"
            )


def _check_geometry(vehicle: Vehicle) -> None:
    """Sections must tile [0, L] in order; stations must lie on the vehicle."""
    expected_start = 0.0
    for index, section in enumerate(vehicle.sections):
        if not math.isclose(section.x_start_m, expected_start, abs_tol=1e-6):
            raise ValueError(
                f"sections[{index}].x_start_m = {section.x_start_m} m: sections must be contiguous "
                f"from the base (expected {expected_start:.6g} m)"
            )
        expected_start = section.x_end_m
    if not math.isclose(expected_start, vehicle.length_m, abs_tol=1e-6):
        raise ValueError(f"vehicle.length_m = {vehicle.length_m} m but the sections end at {expected_start:.6g} m")
    for index, point in enumerate(vehicle.point_masses):
        _require_on_vehicle(point.x_m, vehicle, f"point_masses[{index}].x_m")
    _require_on_vehicle(vehicle.engine.gimbal_x_m, vehicle, "engine.gimbal_x_m")
    _require_on_vehicle(vehicle.gyro_x_m, vehicle, "sensors.gyro_x_m")
    _require_on_vehicle(vehicle.aero.pitch_moment_reference_x_m, vehicle, "aerodynamics.pitch_moment_reference_x_m")
    if vehicle.aero.nose_length_m >= vehicle.length_m:
        raise ValueError("aerodynamics.nose_length_m must be shorter than vehicle.length_m")


def _require_on_vehicle(x_m: float, vehicle: Vehicle, field: str) -> None:
    if not 0.0 <= x_m <= vehicle.length_m:
        raise ValueError(f"{field} = {x_m} m lies outside the vehicle [0, {vehicle.length_m}] m")


def _materials(rows: list[Any]) -> dict[str, Material]:
    materials: dict[str, Material] = {}
    for index, row in enumerate(rows):
        path = f"materials[{index}]"
        _reject_unknown(row, {"name", "yield_stress_pa", "youngs_modulus_pa", "density_kg_m3", "poissons_ratio"}, path)
        material = Material(
            name=_string(row, "name", path),
            yield_stress_pa=_positive(row, "yield_stress_pa", path),
            youngs_modulus_pa=_positive(row, "youngs_modulus_pa", path),
            density_kg_m3=_positive(row, "density_kg_m3", path),
            poissons_ratio=_fraction(row, "poissons_ratio", path, upper=0.5),
        )
        if material.name in materials:
            raise ValueError(f"{path}.name: material {material.name!r} is defined twice")
        materials[material.name] = material
    return materials


def _sections(rows: list[Any], materials: dict[str, Material]) -> tuple[Section, ...]:
    sections = []
    for index, row in enumerate(rows):
        path = f"sections[{index}]"
        _reject_unknown(row, {"name", "x_start_m", "length_m", "wall_thickness_m", "mass_kg", "material"}, path)
        material_name = _string(row, "material", path)
        if material_name not in materials:
            raise ValueError(f"{path}.material: unknown material {material_name!r}; known: {sorted(materials)}")
        sections.append(
            Section(
                name=_string(row, "name", path),
                x_start_m=_non_negative(row, "x_start_m", path),
                length_m=_positive(row, "length_m", path),
                wall_thickness_m=_positive(row, "wall_thickness_m", path),
                mass_kg=_positive(row, "mass_kg", path),
                material=materials[material_name],
            )
        )
    if not sections:
        raise ValueError("sections: at least one section is required")
    _reject_duplicates([section.name for section in sections], "sections")
    return tuple(sections)


def _reject_duplicates(names: list[str], path: str) -> None:
    seen: set[str] = set()
    for index, name in enumerate(names):
        if name in seen:
            raise ValueError(f"{path}[{index}]: {name!r} appears twice")
        seen.add(name)


def _point_masses(rows: list[Any]) -> tuple[PointMass, ...]:
    points = []
    for index, row in enumerate(rows):
        path = f"point_masses[{index}]"
        _reject_unknown(row, {"name", "x_m", "mass_kg"}, path)
        points.append(
            PointMass(
                name=_string(row, "name", path),
                x_m=_finite(row, "x_m", path),
                mass_kg=_positive(row, "mass_kg", path),
            )
        )
    return tuple(points)


def _propellants(rows: list[Any], sections: tuple[Section, ...]) -> tuple[Propellant, ...]:
    by_name = {section.name: section for section in sections}
    propellants = []
    for index, row in enumerate(rows):
        path = f"propellants[{index}]"
        _reject_unknown(row, {"name", "tank", "mass_kg", "free_surface_x_m", "sloshes"}, path)
        tank_name = _string(row, "tank", path)
        if tank_name not in by_name:
            raise ValueError(f"{path}.tank: no section named {tank_name!r}")
        tank = by_name[tank_name]
        free_surface_x_m = _finite(row, "free_surface_x_m", path)
        if not tank.x_start_m < free_surface_x_m <= tank.x_end_m:
            raise ValueError(
                f"{path}.free_surface_x_m = {free_surface_x_m} m lies outside its tank "
                f"{tank_name!r} ({tank.x_start_m}..{tank.x_end_m} m)"
            )
        propellants.append(
            Propellant(
                name=_string(row, "name", path),
                tank=tank,
                mass_kg=_positive(row, "mass_kg", path),
                free_surface_x_m=free_surface_x_m,
                sloshes=_boolean(row, "sloshes", path),
            )
        )
    _reject_duplicates([propellant.name for propellant in propellants], "propellants")
    _reject_duplicates([propellant.tank.name for propellant in propellants], "propellants (tank)")
    return tuple(propellants)


def _flight(table: dict[str, Any]) -> FlightCondition:
    path = "flight"
    _reject_unknown(
        table,
        {
            "velocity_m_s",
            "pitch_angle_deg",
            "mach",
            "altitude_m",
            "dynamic_pressure_pa",
            "thrust_n",
            "axial_force_coefficient",
        },
        path,
    )
    return FlightCondition(
        velocity_m_s=_positive(table, "velocity_m_s", path),
        pitch_angle_rad=math.radians(_finite(table, "pitch_angle_deg", path)),
        mach=_positive(table, "mach", path),
        altitude_m=_non_negative(table, "altitude_m", path),
        dynamic_pressure_pa=_positive(table, "dynamic_pressure_pa", path),
        thrust_n=_positive(table, "thrust_n", path),
        axial_force_coefficient=_non_negative(table, "axial_force_coefficient", path),
    )


def _aerodynamics(table: dict[str, Any]) -> Aerodynamics:
    path = "aerodynamics"
    _reject_unknown(
        table,
        {"normal_force_slope_per_rad", "pitch_moment_slope_per_rad", "pitch_moment_reference_x_m", "nose_length_m"},
        path,
    )
    return Aerodynamics(
        normal_force_slope_per_rad=_positive(table, "normal_force_slope_per_rad", path),
        pitch_moment_slope_per_rad=_finite(table, "pitch_moment_slope_per_rad", path),
        pitch_moment_reference_x_m=_finite(table, "pitch_moment_reference_x_m", path),
        nose_length_m=_positive(table, "nose_length_m", path),
    )


def _engine(table: dict[str, Any]) -> Engine:
    path = "engine"
    _reject_unknown(
        table,
        {
            "gimbal_x_m",
            "swivel_mass_kg",
            "swivel_inertia_kg_m2",
            "gimbal_to_engine_cm_m",
            "servo_natural_frequency_rad_s",
            "servo_damping_ratio",
            "servo_gain",
            "max_deflection_deg",
            "max_deflection_rate_deg_s",
        },
        path,
    )
    return Engine(
        gimbal_x_m=_finite(table, "gimbal_x_m", path),
        swivel_mass_kg=_non_negative(table, "swivel_mass_kg", path),
        swivel_inertia_kg_m2=_non_negative(table, "swivel_inertia_kg_m2", path),
        gimbal_to_engine_cm_m=_non_negative(table, "gimbal_to_engine_cm_m", path),
        servo_natural_frequency_rad_s=_positive(table, "servo_natural_frequency_rad_s", path),
        servo_damping_ratio=_positive(table, "servo_damping_ratio", path),
        servo_gain=_positive(table, "servo_gain", path),
        max_deflection_rad=math.radians(_positive(table, "max_deflection_deg", path)),
        max_deflection_rate_rad_s=math.radians(_positive(table, "max_deflection_rate_deg_s", path)),
    )


def _structure_nodes(table: dict[str, Any]) -> int:
    _reject_unknown(table, {"n_nodes", "damping_ratio"}, "structure")
    value = _required(table, "n_nodes", "structure")
    if not isinstance(value, int) or isinstance(value, bool) or value < 3:
        raise ValueError(f"structure.n_nodes must be an integer >= 3, got {value!r}")
    return value


def _paper_reported(table: dict[str, Any]) -> PaperReported:
    path = "paper_reported"
    _reject_unknown(table, {"mass_kg", "x_cm_m", "iyy_kg_m2", "thrust_arm_m"}, path)
    return PaperReported(
        mass_kg=_positive(table, "mass_kg", path),
        x_cm_m=_positive(table, "x_cm_m", path),
        iyy_kg_m2=_positive(table, "iyy_kg_m2", path),
        thrust_arm_m=_positive(table, "thrust_arm_m", path),
    )


# --------------------------------------------------------------------------------------
# Field helpers: each names the offending entry in its error.


def _reject_unknown(table: Any, allowed: set[str], path: str) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{path or 'vehicle file'} must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        where = f"{path}." if path else ""
        raise ValueError(f"unknown key(s) {', '.join(where + key for key in unknown)}; allowed: {sorted(allowed)}")


def _required(table: dict[str, Any], key: str, path: str) -> Any:
    if key not in table:
        raise ValueError(f"missing required entry {path}.{key}")
    return table[key]


def _table(data: dict[str, Any], key: str) -> dict[str, Any]:
    if key not in data:
        raise ValueError(f"missing required table [{key}]")
    value = data[key]
    if not isinstance(value, dict):
        raise ValueError(f"[{key}] must be a table")
    return value


def _array(data: dict[str, Any], key: str) -> list[Any]:
    if key not in data:
        raise ValueError(f"missing required array of tables [[{key}]]")
    value = data[key]
    if not isinstance(value, list):
        raise ValueError(f"[[{key}]] must be an array of tables")
    return value


def _string(table: dict[str, Any], key: str, path: str) -> str:
    value = _required(table, key, path)
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{path}.{key} must be a non-empty string, got {value!r}")
    return value


def _boolean(table: dict[str, Any], key: str, path: str) -> bool:
    value = _required(table, key, path)
    if not isinstance(value, bool):
        raise ValueError(f"{path}.{key} must be true or false, got {value!r}")
    return value


def _finite(table: dict[str, Any], key: str, path: str) -> float:
    value = _required(table, key, path)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{path}.{key} must be a finite number, got {value!r}")
    return float(value)


def _positive(table: dict[str, Any], key: str, path: str) -> float:
    value = _finite(table, key, path)
    if value <= 0.0:
        raise ValueError(f"{path}.{key} must be positive, got {value}")
    return value


def _non_negative(table: dict[str, Any], key: str, path: str) -> float:
    value = _finite(table, key, path)
    if value < 0.0:
        raise ValueError(f"{path}.{key} must not be negative, got {value}")
    return value


def _fraction(table: dict[str, Any], key: str, path: str, allow_zero: bool = True, upper: float = 1.0) -> float:
    value = _finite(table, key, path)
    if value > upper or value < 0.0 or (value == 0.0 and not allow_zero):
        bound = f"[0, {upper}]" if allow_zero else f"(0, {upper}]"
        raise ValueError(f"{path}.{key} must lie in {bound}, got {value}")
    return value

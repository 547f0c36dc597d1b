"""Bad input raises a ValueError that names the offending entry."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import pytest

from flexlaunch_env.model.modes import compute_modes
from flexlaunch_env.model.statespace import ModelConfig, build_linear_model
from flexlaunch_env.model.vehicle import load_vehicle, vehicle_from_dict


@pytest.fixture()
def raw() -> dict:
    text = resources.files("flexlaunch_env.data").joinpath("pacastro_t63.toml").read_text()
    return tomllib.loads(text)


def test_shipped_file_loads_with_degrees_converted(vehicle):
    assert vehicle.flight.pitch_angle_rad == pytest.approx(1.07687, rel=1e-5)
    assert vehicle.engine.max_deflection_rad == pytest.approx(0.10472, rel=1e-4)
    assert vehicle.shell_radius_m == pytest.approx(0.91496, rel=1e-4)


def test_table1_masses_match_shell_of_named_material(vehicle):
    """The material choice (not in the paper) is what makes 2 pi r t dx rho equal Table 1's mass."""
    for section in vehicle.sections:
        shell_kg = 2 * 3.141592653589793 * vehicle.shell_radius_m * section.wall_thickness_m * section.length_m
        assert section.mass_kg / shell_kg == pytest.approx(section.material.density_kg_m3, rel=0.025), section.name


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["sections"][2].__setitem__("mass_kg", -5.0), r"sections\[2\]\.mass_kg must be positive"),
        (lambda d: d["sections"][0].__setitem__("wall_thickness_m", -1e-3), r"sections\[0\]\.wall_thickness_m must be positive"),
        (lambda d: d["sections"][0].__setitem__("wall_thickness_mm", 1.0), r"unknown key\(s\) sections\[0\]\.wall_thickness_mm"),
        (lambda d: d["flight"].pop("thrust_n"), r"missing required entry flight\.thrust_n"),
        (lambda d: d["sensors"].__setitem__("gyro_x_m", 30.0), r"sensors\.gyro_x_m = 30\.0 m lies outside the vehicle"),
        (lambda d: d["sections"][3].__setitem__("material", "unobtainium"), r"sections\[3\]\.material: unknown material"),
        (
            lambda d: d["propellants"][0].__setitem__("free_surface_x_m", 7.0),
            r"propellants\[0\]\.free_surface_x_m = 7\.0 m lies outside",
        ),
        (
            lambda d: d["sections"][1].__setitem__("x_start_m", 3.0),
            r"sections\[1\]\.x_start_m = 3\.0 m: sections must be contiguous",
        ),
        (lambda d: d["flight"].__setitem__("velocity_m_s", float("nan")), r"flight\.velocity_m_s must be a finite number"),
        (lambda d: d["structure"].__setitem__("n_nodes", 4.5), r"structure\.n_nodes must be an integer"),
        (
            lambda d: d["sloshing"].__setitem__("tanks", ["fuel tank 1"]),
            r"sloshing\.tanks is no longer read: mark each sloshing propellant with sloshes = true",
        ),
        (
            lambda d: d["propellants"][2].update(free_surface_x_m=18.299, sloshes=True),
            r"propellants\[2\]\.sloshes = true but 'fuel 2' fills its tank 'fuel tank 2' to the top",
        ),
        (lambda d: d["propellants"][0].__setitem__("sloshes", "yes"), r"propellants\[0\]\.sloshes must be true or false"),
        (lambda d: d["propellants"][0].pop("sloshes"), r"missing required entry propellants\[0\]\.sloshes"),
        (lambda d: d.__setitem__("extras", {}), r"unknown key\(s\) extras"),
        (lambda d: d.pop("engine"), r"missing required table \[engine\]"),
        (lambda d: d["materials"][0].__setitem__("poissons_ratio", 0.7), r"materials\[0\]\.poissons_ratio must lie in"),
        (lambda d: d["sections"][1].__setitem__("name", "aft skirt 1"), r"sections\[1\]: 'aft skirt 1' appears twice"),
        (lambda d: d["propellants"][1].__setitem__("name", "fuel 1"), r"propellants\[1\]: 'fuel 1' appears twice"),
    ],
)
def test_bad_vehicle_entries_name_the_field(raw, mutate, message):
    data = copy.deepcopy(raw)
    mutate(data)
    with pytest.raises(ValueError, match=message):
        vehicle_from_dict(data)


def test_malformed_and_missing_files(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[vehicle\nname = 'x'")
    with pytest.raises(ValueError, match="is not valid TOML"):
        load_vehicle(broken)
    with pytest.raises(ValueError, match="does not exist"):
        load_vehicle(tmp_path / "absent.toml")


def test_too_few_nodes_for_key_stations(raw):
    data = copy.deepcopy(raw)
    data["structure"]["n_nodes"] = 5
    with pytest.raises(ValueError, match="fewer than the 17 key stations"):
        compute_modes(vehicle_from_dict(data))


def test_model_options_are_validated(vehicle):
    with pytest.raises(ValueError, match="n_bending_modes = 500: the model has"):
        build_linear_model(ModelConfig(n_bending_modes=500), vehicle)
    with pytest.raises(ValueError, match="n_bending_modes must be a non-negative integer"):
        ModelConfig(n_bending_modes=-1)
    with pytest.raises(ValueError, match="sloshing = 'wobbly'"):
        ModelConfig(sloshing="wobbly")
    with pytest.raises(ValueError, match=r"x_gyro_m = 26\.0 m lies outside the vehicle"):
        build_linear_model(ModelConfig(x_gyro_m=26.0), vehicle)
    with pytest.raises(ValueError, match=r"x_gyro_m = -1\.0 m lies outside the vehicle"):
        build_linear_model(ModelConfig(), vehicle).sensor_matrix(-1.0)
    with pytest.raises(TypeError):
        ModelConfig(n_modes=4)


def test_the_model_folder_imports_no_gymnasium_and_no_numba():
    """flexlaunch_env/model/ (vehicle file to state space and linear analysis) reads numpy, scipy
    and python-control only: no module there imports gymnasium or numba, or the layers built on
    the model (simulator, envs, tools)."""
    import ast
    from pathlib import Path

    import flexlaunch_env.model

    folder = Path(flexlaunch_env.model.__file__).parent
    allowed_inside = {"flexlaunch_env.model", "flexlaunch_env.model.layout"}
    modules = sorted(folder.glob("*.py"))
    assert {path.stem for path in modules} >= {"vehicle", "beam", "modes", "slosh", "aero", "statespace", "analysis"}
    for path in modules:
        for node in ast.walk(ast.parse(path.read_text())):
            names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] not in {"gymnasium", "numba", "torch", "stable_baselines3"}, (path.name, name)
                if name.startswith("flexlaunch_env"):
                    assert any(name == inside or name.startswith(inside + ".") for inside in allowed_inside), (path.name, name)


def test_the_simulator_folder_imports_neither_gymnasium_nor_the_tools():
    """flexlaunch_env/sim/ builds on the model only: no gymnasium, torch or SB3, and nothing from
    the envs (flexlaunch_env.env, .sb3) or the tools."""
    import ast
    from pathlib import Path

    import flexlaunch_env.sim

    for path in sorted(Path(flexlaunch_env.sim.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] not in {"gymnasium", "torch", "stable_baselines3"}, (path.name, name)
                if name.startswith("flexlaunch_env"):
                    assert name.startswith(("flexlaunch_env.model", "flexlaunch_env.sim")), (path.name, name)


def test_a_folder_or_a_binary_file_as_vehicle_file_is_named(tmp_path):
    """Protects load_vehicle's messages (issue #16): a folder and a binary file say what they
    are instead of an IsADirectoryError or a UnicodeDecodeError."""
    with pytest.raises(ValueError, match="is a folder; give a vehicle TOML file"):
        load_vehicle(tmp_path)
    binary = tmp_path / "vehicle.toml"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(ValueError, match=r"is not a text \(UTF-8 TOML\) file"):
        load_vehicle(binary)

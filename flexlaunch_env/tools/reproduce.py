"""`flexlaunch reproduce`: this model's numbers beside the paper's, as Markdown, JSON and PNG.

One row per number of Section VI and Tables 3-4: paper value, model value, relative
difference, and a note where they differ for a known reason. Every flexible number is also
given under the paper's sign convention (``ModelConfig(convention="paper")``), the reading
behind the paper's Figs. 13-14; the model's own column is the physical convention.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexlaunch_env.model import paper_values as paper
from flexlaunch_env.model.analysis import (
    Pole,
    aerodynamic_damping_ratio,
    closed_loop_matrix,
    closed_loop_poles,
    flexible_mode_poles,
    loop_margins,
    minimum_stabilising_kp,
    nearest_pole,
    poles,
    slowest_real_pole,
)
from flexlaunch_env.model.calibration import (
    backsolve_flight_condition,
    isa_dynamic_pressure_pa,
    paper_mass_properties,
    refit_paper_slosh_factors,
)
from flexlaunch_env.model.layout import FloatArray, SensedObservation
from flexlaunch_env.model.modes import compute_modes
from flexlaunch_env.model.slosh import slosh_frequency_rad_s, specific_force_m_s2
from flexlaunch_env.model.statespace import LinearModel, ModelConfig, build_linear_model
from flexlaunch_env.model.vehicle import Vehicle, load_vehicle

KP_SERVO, KD_SERVO = paper.PD_RIGID_SERVO["kp"], paper.PD_RIGID_SERVO["kd"]
KP_IDEAL, KD_IDEAL = paper.PD_RIGID_IDEAL["kp"], paper.PD_RIGID_IDEAL["kd"]


@dataclass
class Row:
    quantity: str
    paper: float | None
    model: float
    note: str = ""
    paper_convention: float | None = None  # the same number under convention="paper"

    @property
    def relative_difference(self) -> float | None:
        if self.paper is None or self.paper == 0.0:
            return None
        return (self.model - self.paper) / abs(self.paper)


@dataclass
class Reproduction:
    """Everything ``flexlaunch reproduce`` reports."""

    rows: list[Row] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    def add(
        self,
        quantity: str,
        paper_value: float | None,
        model_value: float,
        note: str = "",
        paper_convention: float | None = None,
    ) -> None:
        convention = None if paper_convention is None else float(paper_convention)
        self.rows.append(Row(quantity, paper_value, float(model_value), note, convention))


def _pole_summary(pole: Pole) -> dict[str, float]:
    return {"omega_rad_s": pole.omega_rad_s, "zeta": pole.zeta}


def compute_reproduction(vehicle: Vehicle | None = None) -> Reproduction:
    """Build every model of Section VI and collect the comparison."""
    vehicle = load_vehicle() if vehicle is None else vehicle
    result = Reproduction()
    _mass_and_modes(vehicle, result)
    _rigid_body(vehicle, result)
    _flexible(vehicle, result)
    fig12_deflection(vehicle, result)
    return result


def _mass_and_modes(vehicle: Vehicle, result: Reproduction) -> None:
    dry = compute_modes(vehicle, "none")
    beam = dry.beam
    result.add("total mass (kg)", paper.MASS_KG, beam.total_mass_kg, "Table 1 + Section III masses sum to 20,324.5 kg")
    result.add("x_cm (m)", paper.X_CM_M, beam.x_cm_m, "from Table 1 and the stated free surfaces; paper's L_e implies 12.0034")
    result.add("I_yy (kg m^2)", paper.IYY_KG_M2, beam.iyy_kg_m2)
    result.add("L_e = x_cm - x_e (m)", paper.THRUST_ARM_M, beam.x_cm_m - vehicle.engine.gimbal_x_m)
    qbar, thrust, rms = backsolve_flight_condition(vehicle)
    result.add(
        "dynamic pressure, back-solved (Pa)",
        None,
        vehicle.flight.dynamic_pressure_pa,
        f"least squares on Section VI poles gives {qbar:.0f} Pa (RMS {100 * rms:.2f} %)",
    )
    result.add(
        "dynamic pressure, ISA 11 km (Pa)", None, isa_dynamic_pressure_pa(vehicle), "independent check of the back-solved value"
    )
    result.add("thrust, back-solved (N)", None, vehicle.flight.thrust_n, f"least squares gives {thrust:.0f} N")
    stated = paper_mass_properties(vehicle)
    qbar_stated, thrust_stated, rms_stated = backsolve_flight_condition(vehicle, stated)
    note = "the same fit with the paper's stated m, x_cm = x_e + L_e and I_yy in place of Table 1's"
    result.add(
        "dynamic pressure, back-solved with the paper's mass (Pa)", None, qbar_stated, f"{note}; RMS {100 * rms_stated:.2f} %"
    )
    result.add("thrust, back-solved with the paper's mass (N)", None, thrust_stated, note)
    result.summary["backsolve_paper_mass"] = {
        "dynamic_pressure_pa": qbar_stated,
        "thrust_n": thrust_stated,
        "rms_residual": rms_stated,
    }
    result.summary["backsolve_table1_mass"] = {"dynamic_pressure_pa": qbar, "thrust_n": thrust, "rms_residual": rms}
    euler = compute_modes(vehicle, "none", shear_deformation=False)
    for index, reference in enumerate(paper.BENDING_RAD_S):
        result.add(f"bending mode {index + 1}, no sloshing (rad/s)", reference, dry.omega_rad_s[index], "Timoshenko beam")
        result.add(
            f"bending mode {index + 1}, Euler-Bernoulli (rad/s)",
            reference,
            euler.omega_rad_s[index],
            "shear flexibility neglected",
        )
    paper_slosh = compute_modes(vehicle, "paper")
    mechanical = compute_modes(vehicle, "mechanical")
    specific_force = specific_force_m_s2(vehicle, beam.total_mass_kg)
    result.add(
        "axial specific force (T - D)/m (m/s^2)",
        None,
        specific_force,
        "settles the liquid; gravity acts on tank and liquid alike",
    )
    for propellant in vehicle.propellants:
        omega = slosh_frequency_rad_s(vehicle.shell_radius_m, propellant.depth_m, specific_force)
        role = "sloshes in the model" if propellant.sloshes else "held rigid (sloshes = false)"
        result.add(f"SP-106 first slosh mode, {propellant.name}, uncoupled (rad/s)", None, omega, role)
    if vehicle.sloshing_propellants:
        factors, refit, refit_rms = refit_paper_slosh_factors(vehicle)
    else:  # nothing to soften: no refit
        factors, refit, refit_rms = {}, np.full(len(paper.SLOSHING_MODES_RAD_S), np.nan), math.nan
    factor_text = ", ".join(f"{name} {value:.3g}" for name, value in factors.items())
    for index, reference in enumerate(paper.SLOSHING_MODES_RAD_S):
        note = "factor calibrated to this value" if index == 0 else ""
        result.add(f"sloshing column mode {index + 1}, paper method (rad/s)", reference, paper_slosh.omega_rad_s[index], note)
        note = f"one EI factor per region ({factor_text}), fit to all six; RMS {100 * refit_rms:.0f} %" if index == 0 else ""
        result.add(f"sloshing column mode {index + 1}, paper method refit (rad/s)", reference, refit[index], note)
        result.add(f"sloshing column mode {index + 1}, spring-mass (rad/s)", reference, mechanical.omega_rad_s[index])
    result.summary.update(
        mass_kg=beam.total_mass_kg,
        x_cm_m=beam.x_cm_m,
        iyy_kg_m2=beam.iyy_kg_m2,
        thrust_n=vehicle.flight.thrust_n,
        dynamic_pressure_pa=vehicle.flight.dynamic_pressure_pa,
        bending_rad_s=[float(w) for w in dry.omega_rad_s[:4]],
        sloshing_modes_rad_s=[float(w) for w in paper_slosh.omega_rad_s[:6]],
        mechanical_slosh_rad_s=[float(w) for w in mechanical.omega_rad_s[: mechanical.n_slosh_modes]],
        mechanical_sloshing_column_rad_s=[float(w) for w in mechanical.omega_rad_s[:6]],
        sloshing_refit_rad_s=[float(w) for w in refit],
        sloshing_refit_rms_residual=refit_rms,
        sloshing_refit_factors=factors,
        specific_force_m_s2=specific_force,
        sloshing_rms_residual={
            "paper": _rms_relative(paper_slosh.omega_rad_s[:6], paper.SLOSHING_MODES_RAD_S),
            "paper_refit": refit_rms,
            "mechanical": _rms_relative(mechanical.omega_rad_s[:6], paper.SLOSHING_MODES_RAD_S),
        },
    )


def _rms_relative(values: FloatArray, references: tuple[float, ...]) -> float:
    return float(np.sqrt(np.mean((np.asarray(values) / np.asarray(references) - 1.0) ** 2)))


def _rigid_body(vehicle: Vehicle, result: Reproduction) -> None:
    rigid = build_linear_model(ModelConfig(n_bending_modes=0, servo=False), vehicle)
    eigenvalues = sorted(np.linalg.eigvals(rigid.A).real)
    for value, reference in zip(eigenvalues, sorted(paper.RIGID_EIGENVALUES), strict=True):
        result.add("rigid eigenvalue of A_RR (1/s)", reference, value)
    result.add("minimum stabilising Kp, Kd = 0", paper.MIN_KP_WITHOUT_KD, minimum_stabilising_kp(rigid, 0.0))
    ideal = closed_loop_poles(rigid, KP_IDEAL, KD_IDEAL)
    ideal_rigid, ideal_drift = nearest_pole(ideal, paper.PD_RIGID_IDEAL["omega_rad_s"]), slowest_real_pole(ideal)
    result.add("PD 4/1.2, ideal actuator: omega (rad/s)", paper.PD_RIGID_IDEAL["omega_rad_s"], ideal_rigid.omega_rad_s)
    result.add("PD 4/1.2, ideal actuator: zeta", paper.PD_RIGID_IDEAL["zeta"], ideal_rigid.zeta)
    result.add("PD 4/1.2, ideal actuator: drift eigenvalue", paper.PD_RIGID_IDEAL["drift_eigenvalue"], ideal_drift.value.real)

    servo = build_linear_model(ModelConfig(n_bending_modes=0, servo=True), vehicle)
    servo_pair = nearest_pole(poles(servo.A), paper.SERVO_OPEN_LOOP["omega_rad_s"])
    result.add("servo open loop: omega (rad/s)", paper.SERVO_OPEN_LOOP["omega_rad_s"], servo_pair.omega_rad_s)
    result.add("servo open loop: zeta", paper.SERVO_OPEN_LOOP["zeta"], servo_pair.zeta)
    high = closed_loop_poles(servo, KP_IDEAL, KD_IDEAL)
    high_rigid = nearest_pole(high, paper.PD_RIGID_SERVO_HIGH_GAIN["omega_rad_s"])
    result.add("PD 4/1.2 with servo: omega (rad/s)", paper.PD_RIGID_SERVO_HIGH_GAIN["omega_rad_s"], high_rigid.omega_rad_s)
    result.add("PD 4/1.2 with servo: zeta", paper.PD_RIGID_SERVO_HIGH_GAIN["zeta"], high_rigid.zeta)
    closed = closed_loop_poles(servo, KP_SERVO, KD_SERVO)
    rigid_pole = nearest_pole(closed, paper.PD_RIGID_SERVO["omega_rad_s"])
    engine_pole = nearest_pole(closed, paper.PD_RIGID_SERVO["engine_omega_rad_s"])
    drift = slowest_real_pole(closed)
    result.add("PD 2.8/0.9 with servo: rigid omega (rad/s)", paper.PD_RIGID_SERVO["omega_rad_s"], rigid_pole.omega_rad_s)
    result.add("PD 2.8/0.9 with servo: rigid zeta", paper.PD_RIGID_SERVO["zeta"], rigid_pole.zeta)
    result.add("PD 2.8/0.9 with servo: engine omega (rad/s)", paper.PD_RIGID_SERVO["engine_omega_rad_s"], engine_pole.omega_rad_s)
    result.add("PD 2.8/0.9 with servo: engine zeta", paper.PD_RIGID_SERVO["engine_zeta"], engine_pole.zeta)
    result.add("PD 2.8/0.9 with servo: drift eigenvalue", paper.PD_RIGID_SERVO["drift_eigenvalue"], drift.value.real)
    margins = loop_margins(servo, KP_SERVO, KD_SERVO)
    note = "loop broken at the actuator input; the paper's loop definition is not stated"
    result.add(
        "rigid + servo: upper gain margin (dB)",
        paper.EPS_MARGINS["gain_margin_db"],
        margins.upper_gain_margin_db,
        note + "; paper: eps_T loop",
    )
    result.add(
        "rigid + servo: upper gain margin at (rad/s)",
        paper.EPS_MARGINS["gain_frequency_rad_s"],
        margins.upper_gain_margin_rad_s,
        note + "; paper: eps_T loop",
    )
    result.add(
        "rigid + servo: lower gain margin (dB)",
        None,
        margins.lower_gain_margin_db,
        "open-loop unstable plant: gain may fall this far",
    )
    result.add(
        "rigid + servo: phase margin (deg)",
        paper.EPS_MARGINS["phase_margin_deg"],
        margins.phase_margin_deg,
        "paper's value is for its eps_T loop",
    )
    result.add(
        "rigid + servo: phase margin at (rad/s)",
        paper.EPS_MARGINS["phase_frequency_rad_s"],
        margins.phase_margin_rad_s,
        "paper's value is for its eps_T loop",
    )
    result.summary.update(
        rigid_eigenvalues=[float(v) for v in eigenvalues],
        pd_rigid_ideal={"kp": KP_IDEAL, "kd": KD_IDEAL, **_pole_summary(ideal_rigid), "drift_eigenvalue": ideal_drift.value.real},
        servo_open_loop=_pole_summary(servo_pair),
        pd_rigid_servo={
            "kp": KP_SERVO,
            "kd": KD_SERVO,
            **_pole_summary(rigid_pole),
            "engine_omega_rad_s": engine_pole.omega_rad_s,
            "engine_zeta": engine_pole.zeta,
            "drift_eigenvalue": drift.value.real,
        },
        rigid_servo_margins=dataclasses.asdict(margins),
    )


def flexible_model(vehicle: Vehicle, n_bending_modes: int, zeta_s: float, **options: Any) -> LinearModel:
    return build_linear_model(ModelConfig(n_bending_modes=n_bending_modes, structural_damping_ratio=zeta_s, **options), vehicle)


def flexible_numbers(vehicle: Vehicle, convention: str) -> dict[str, Any]:
    """Section VI's flexible results under PD 2.8/0.9 with the servo, for one sign convention."""
    zeta_s = vehicle.structural_damping_ratio
    numbers: dict[str, Any] = {}
    for key, damping in (("undamped", 0.0), ("damped", zeta_s)):
        one = flexible_model(vehicle, 1, damping, convention=convention)
        closed = closed_loop_poles(one, KP_SERVO, KD_SERVO)
        mode = flexible_mode_poles(one, closed)[0]
        numbers[f"one_mode_{key}"] = {
            "omega_rad_s": mode.omega_rad_s,
            "zeta": mode.zeta,
            "rigid_omega_rad_s": nearest_pole(closed, paper.ONE_MODE["rigid_omega_rad_s"]).omega_rad_s,
        }
        four = flexible_model(vehicle, 4, damping, convention=convention)
        numbers[f"pd_flex_zeta_{key}"] = [
            pole.zeta for pole in flexible_mode_poles(four, closed_loop_poles(four, KP_SERVO, KD_SERVO))
        ]
        if key == "damped":
            numbers["one_mode_margins"] = loop_margins(one, KP_SERVO, KD_SERVO)
    numbers["rigid_omega_with_1_mode_rad_s"] = numbers["one_mode_damped"]["rigid_omega_rad_s"]
    numbers["aero_damping"] = list(aerodynamic_damping_ratio(flexible_model(vehicle, 4, 0.0, convention=convention)))
    numbers["headline"] = headline_stability(vehicle, convention)
    numbers["fig13"] = fig13_limit_cycle(vehicle, convention)
    return numbers


def _flexible(vehicle: Vehicle, result: Reproduction) -> None:
    model, other = flexible_numbers(vehicle, "physical"), flexible_numbers(vehicle, "paper")
    for key, label, reference in (
        ("one_mode_undamped", "zeta_s = 0", paper.ONE_MODE["zeta_undamped"]),
        ("one_mode_damped", "zeta_s = 0.015", paper.ONE_MODE["zeta_damped"]),
    ):
        ours, theirs = model[key], other[key]
        result.add(
            f"1 mode, {label}: bending omega (rad/s)",
            paper.ONE_MODE["omega_rad_s"],
            ours["omega_rad_s"],
            "",
            theirs["omega_rad_s"],
        )
        note = "sign: see aerodynamic damping" if key == "one_mode_undamped" else ""
        result.add(f"1 mode, {label}: bending zeta", reference, ours["zeta"], note, theirs["zeta"])
        result.add(
            f"1 mode, {label}: rigid omega (rad/s)",
            paper.ONE_MODE["rigid_omega_rad_s"],
            ours["rigid_omega_rad_s"],
            "rigid + servo alone: 4.9 (paper), see above",
            theirs["rigid_omega_rad_s"],
        )
    for key, damping, references in (
        ("pd_flex_zeta_undamped", 0.0, paper.PD_FLEX_ZETA_UNDAMPED),
        ("pd_flex_zeta_damped", vehicle.structural_damping_ratio, paper.PD_FLEX_ZETA_DAMPED),
    ):
        for index, reference in enumerate(references):
            result.add(
                f"4 modes, zeta_s = {damping:g}: zeta of bending mode {index + 1}",
                reference,
                model[key][index],
                "",
                other[key][index],
            )
    note = "actuator-input loop with bending mode 1; paper's eps_T loop value (definition not stated)"
    ours, theirs = model["one_mode_margins"], other["one_mode_margins"]
    result.add(
        "1 mode: upper gain margin (dB)",
        paper.FLEX_EPS_MARGINS["gain_margin_db"],
        ours.upper_gain_margin_db,
        note,
        theirs.upper_gain_margin_db,
    )
    result.add(
        "1 mode: phase margin (deg)",
        paper.FLEX_EPS_MARGINS["phase_margin_deg"],
        ours.phase_margin_deg,
        note,
        theirs.phase_margin_deg,
    )
    for index, (value, paper_value) in enumerate(zip(model["aero_damping"], other["aero_damping"], strict=True)):
        result.add(
            f"quasi-steady aerodynamic damping, mode {index + 1}", None, value, "positive: aero damps lateral motion", paper_value
        )
    result.add(
        "Fig. 13 case: time on the 100 deg/s rate limit in 10 s (s)",
        None,
        model["fig13"]["rate_limit_time_s"],
        "paper: the swivel limit-cycles on the rate limit",
        other["fig13"]["rate_limit_time_s"],
    )
    result.add(
        "Fig. 13 case: RMS swivel rate after 3 s (deg/s)",
        None,
        model["fig13"]["rms_rate_after_3s_deg_s"],
        "",
        other["fig13"]["rms_rate_after_3s_deg_s"],
    )
    result.add(
        "Fig. 13 case: largest |theta - 2 deg| after 3 s (deg)",
        None,
        model["fig13"]["theta_excursion_after_3s_deg"],
        "paper: theta settles near 2 deg",
        other["fig13"]["theta_excursion_after_3s_deg"],
    )
    result.summary.update(pd_flex_zeta_undamped=model["pd_flex_zeta_undamped"], pd_flex_zeta_damped=model["pd_flex_zeta_damped"])
    result.summary["headline"] = model["headline"]
    result.summary["headline_paper_convention"] = other["headline"]
    for name, numbers in (("convention_physical", model), ("convention_paper", other)):
        result.summary[name] = {
            "pd_flex_zeta_undamped": numbers["pd_flex_zeta_undamped"],
            "pd_flex_zeta_damped": numbers["pd_flex_zeta_damped"],
            "rigid_omega_with_1_mode_rad_s": numbers["rigid_omega_with_1_mode_rad_s"],
            "fig13_rate_limit_time_s": numbers["fig13"]["rate_limit_time_s"],
            "fig13_rms_rate_after_3s_deg_s": numbers["fig13"]["rms_rate_after_3s_deg_s"],
        }


def headline_stability(vehicle: Vehicle, convention: str = "physical") -> dict[str, Any]:
    """Largest closed-loop real part under PD 2.8/0.9 for the paper's sensor/sloshing cases."""
    cases: dict[str, Any] = {}
    for sensor, x_gyro in (("ideal", None), (f"gyro_{vehicle.gyro_x_m:g}m", vehicle.gyro_x_m)):
        for sloshing in ("none", "paper", "mechanical"):
            model = flexible_model(
                vehicle, 4, vehicle.structural_damping_ratio, sloshing=sloshing, x_gyro_m=x_gyro, convention=convention
            )
            worst = float(np.max(np.linalg.eigvals(closed_loop_matrix(model, KP_SERVO, KD_SERVO)).real))
            cases[f"{sensor}/{sloshing}"] = {"max_real_part": worst, "stable": worst < 0.0}
    return cases


def fly_paper_pd(vehicle: Vehicle, seeds: list[int], **options: Any) -> dict[str, FloatArray]:
    """The paper's PD (Kp 2.8, Kd 0.9 s, on the sensed error and rate) flying ``len(seeds)``
    launchers of one configuration (``config.EnvConfig`` options) with no autoreset. Returns each
    signal as (n_steps, n_seeds)."""
    from flexlaunch_env.sim.core import LauncherCore, make_config

    config = make_config(**options)
    core = LauncherCore(config, len(seeds), vehicle)
    core.reset_rows(np.arange(len(seeds)), seeds)
    observation = core.initial_observation()
    traces: dict[str, list[FloatArray]] = {}
    for _ in range(config.max_steps):
        error_rad = observation[:, SensedObservation.THETA_ERROR_RAD].astype(float)
        command_rad = KP_SERVO * error_rad - KD_SERVO * observation[:, SensedObservation.Q_MEAS_RAD_S].astype(float)
        step = core.step(np.clip(command_rad / core.action_scale_rad, -1.0, 1.0))
        observation = step.observation
        for name, values in step.signal_dict().items():
            traces.setdefault(name, []).append(values.copy())
    return {name: np.array(values) for name, values in traces.items()}


def fig13_limit_cycle(vehicle: Vehicle, convention: str) -> dict[str, float]:
    """Figs. 13-14's case (4 modes, gyros, no sloshing, 2 deg step) without turbulence, 10 s."""
    trace = fly_paper_pd(vehicle, [0], preset="fig13_calm", convention=convention, episode_length_s=10.0)
    after_3s = trace["time_s"][:, 0] > 3.0
    rate_deg_s = np.degrees(trace["eps_dot_rad_s"][after_3s, 0])
    error_deg = np.degrees(trace["theta_rad"] - trace["theta_cmd_rad"])[after_3s, 0]
    return {
        "rate_limit_time_s": float(trace["time_on_rate_limit_s"].sum()),
        "rms_rate_after_3s_deg_s": float(np.sqrt(np.mean(rate_deg_s**2))),
        "theta_excursion_after_3s_deg": float(np.max(np.abs(error_deg))),
    }


FIG12_TIME_S = 1.2  # Fig. 12: the deformation at t = 1.2 s
FIG12_SEEDS = list(range(20))


def fig12_deflection(vehicle: Vehicle, result: Reproduction) -> None:
    """Fig. 12's case (2 deg step, ideal sensors, severe turbulence) for each sloshing model:
    the largest |u(x)| over the vehicle in the first 1.2 s, and at t = 1.2 s itself; medians
    and ranges over 20 turbulence seeds, and the time of the largest deflection without
    turbulence."""
    largest: dict[str, float] = {}
    at_instant: dict[str, float] = {}
    for sloshing in ("none", "mechanical", "paper"):
        trace = fly_paper_pd(vehicle, FIG12_SEEDS, preset="fig12", sloshing=sloshing, episode_length_s=FIG12_TIME_S)
        calm = fly_paper_pd(vehicle, [0], preset="fig12", sloshing=sloshing, turbulence="none", episode_length_s=FIG12_TIME_S)
        peak_mm = 1e3 * trace["peak_deflection_m"]  # the episode ends at t = 1.2 s
        over_window, at_end = peak_mm.max(axis=0), peak_mm[-1]
        largest[sloshing], at_instant[sloshing] = float(np.median(over_window)), float(np.median(at_end))
        calm_time_s = float(calm["time_s"][int(np.argmax(calm["peak_deflection_m"][:, 0])), 0])
        result.add(
            f"Fig. 12: largest deflection in 0-1.2 s, sloshing {sloshing} (mm)",
            1e3 * paper.PEAK_DEFLECTION_M,
            largest[sloshing],
            f"median of 20 turbulence seeds, range {over_window.min():.1f}-{over_window.max():.1f} mm; "
            f"without turbulence the largest is at t = {calm_time_s:.2f} s",
        )
        result.add(
            f"Fig. 12: deflection at t = 1.2 s, sloshing {sloshing} (mm)",
            None,
            at_instant[sloshing],
            f"median of 20 seeds, range {at_end.min():.1f}-{at_end.max():.1f} mm",
        )
    result.summary["fig12_max_deflection_mm"] = largest
    result.summary["fig12_deflection_at_1p2s_mm"] = at_instant


# --------------------------------------------------------------------------------------
# Output


def markdown_report(result: Reproduction) -> str:
    lines = [
        "# flexlaunch reproduction of Mooij & Gransden (2016), t = 63 s",
        "",
        "Paper values from Sections III-VI and Tables 3-4; model values from this package "
        "(physical sign convention). Relative difference = (model - paper) / |paper|. "
        "The column 'paper convention' gives the same flexible number with the section rotation "
        'taken as +dphi/dx and the printed Eq. [32] damping sign (`convention="paper"`), the '
        "reading that reproduces the paper's Figs. 13-14; it is not the physics of Fig. 3.",
        "",
        "| quantity | paper | model | rel. diff | paper convention | note |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for row in result.rows:
        paper_text = "-" if row.paper is None else f"{row.paper:.4g}"
        diff = row.relative_difference
        diff_text = "-" if diff is None else f"{100 * diff:+.1f} %"
        convention_text = "" if row.paper_convention is None else f"{row.paper_convention:.4g}"
        lines.append(f"| {row.quantity} | {paper_text} | {row.model:.4g} | {diff_text} | {convention_text} | {row.note} |")
    lines += ["", "## Closed-loop stability, PD Kp = 2.8, Kd = 0.9 s, 4 bending modes, zeta_s = 0.015", ""]
    lines += [
        "| sensors / sloshing | max Re(s) (1/s) | stable | paper convention: max Re(s) | stable |",
        "|---|---:|---|---:|---|",
    ]
    for case, values in result.summary["headline"].items():
        other = result.summary["headline_paper_convention"][case]
        lines.append(
            f"| {case} | {values['max_real_part']:.4f} | {'yes' if values['stable'] else 'NO'} "
            f"| {other['max_real_part']:.4f} | {'yes' if other['stable'] else 'NO'} |"
        )
    lines += ["", FINDINGS]
    return "\n".join(lines) + "\n"


FINDINGS = """## Where the model and the paper differ, and why

The numbers quoted in this section are those of the shipped vehicle file
(`pacastro_t63.toml`); the tables above are this run's.

- **Mass properties.** Table 1 plus the four propellant masses sum to 20,324.5 kg, 2.1 % below
  the stated 20,762 kg, and put the centre of mass at 11.46 m, not 12.09 m (Section IV's
  L_e = 9.8034 m implies 12.0 m). No placement of the missing 437 kg on the vehicle can move
  the centre of mass that far, so the paper's stated totals come from data it does not print.
  I_yy agrees to 0.01 %.
- **Thrust and dynamic pressure** are not in the paper; both are back-solved from its poles
  (11 numbers, 2 unknowns). With Table 1's mass properties: qbar = 41.0 kPa, T = 546 kN
  (RMS 0.93 %); qbar is 7 % below the ISA value at 11 km because C_ma about this model's
  (lower) centre of mass is 7 % larger. With the paper's stated m, L_e and I_yy instead:
  qbar = 44.1 kPa, within 0.3 % of ISA (44.2 kPa), and T = 516 kN (RMS 0.95 %). So the
  paper's own rigid model most likely used its stated mass properties and the ISA density.
  The default stays Table 1's: the beam (modes, slosh, loads) and the rigid body must share
  one mass distribution, and the two fits are equally good; the paper-mass fit is a
  diagnostic (`calibration.paper_mass_properties`).
- **Bending frequencies.** An Euler-Bernoulli beam of the Table 1 sections overestimates
  modes 3-4 by ~25 %; the shear flexibility of the thin-walled tube (Timoshenko beam, as
  NASTRAN's beam elements include when given shear factors) brings modes 1-3 within 6 %;
  mode 4 stays 13 % below Table 4. The node layout, the frustum geometry and the section
  materials are not in the paper (see the vehicle file), so a gap of this size is expected.
- **Table 3** (first two modes at t = 35 s and 126 s) cannot be reproduced: the paper gives
  propellant masses and free surfaces at t = 63 s only. Its 63 s row equals Table 4.
- **Margins.** The paper does not say where it breaks its loops. Broken at the actuator
  input, the rigid + servo loop has an upper gain margin of 14.2 dB at 21.1 rad/s (paper's
  eps_T loop: 13.2 dB at 22.9 rad/s) and, the plant being open-loop unstable, a lower gain
  margin of -12 dB. The paper's theta-loop 20.1 dB and its flexible-loop values (including
  a negative phase margin at 3.5 rad/s) have no counterpart in that definition.
- **Sloshing liquid** settles under the specific force (T - D)/m = 26.9 m/s^2; gravity acts on
  tank and liquid alike (an earlier model subtracted g sin(theta0), 18.3 m/s^2). NASA SP-106 then
  gives 7.13 and 7.34 rad/s for the stage-1 tanks, Table 4's 7.0 and 7.5. The stage-2 tanks are
  partially filled too (4.44 and 6.56 rad/s) but Table 4 lists only two slosh modes and
  nothing below 7.0, so they are held rigid by default (`sloshes` per tank in the vehicle file).
- **Spring-mass analogue.** SP-106's spring at L_1 reproduces the liquid's pressure moment only
  with the displaced slosh mass's weight moment m_1 a (y_1 - w); the beam model lets the spring
  act at the pendulum hinge, l_1 = a / omega_1^2 (~0.5 m) higher, which carries that moment,
  and places the fixed liquid so the analogue keeps the liquid's centre of mass. Checked under a
  quasi-static lateral acceleration: force exact, moment within 0.5 % (the higher slosh modes).
- **Paper sloshing method.** Lowering EI over the liquid gives one low mode per softened
  region and lowers every bending mode; with the factor set so the first mode is 7.0 rad/s,
  the second lies near 39 rad/s, not 7.5, and the bending modes fall instead of rising as
  Table 4 shows. A least-squares refit of one factor per region to all six Table 4
  frequencies misses by 47 % RMS: no pair of factors gives 7.0 and 7.5 together. Table 4's
  pattern (two close low modes, bending modes slightly raised) is what a model that takes the
  sloshing liquid's mass off the structure gives: the spring-mass model reproduces it within
  4.7 % and 16 % for the slosh pair and 13 % RMS over the column. The figure presets
  (Figs. 10-12, 15-16) therefore fly the spring-mass model; `*_paper_sloshing` presets fly
  the paper's method.
- **Figs. 15-16 divergence.** With gyros at 21.5 m, the paper's PD diverges with the
  lowered-stiffness model (+2.7 1/s) through that method's 7 rad/s hinge mode, which Table 4
  does not support, so the agreement with Figs. 15-16 is fortuitous. With the spring-mass
  model the same loop is stable (-0.05 1/s). With ideal sensors the spring-mass model is
  slowly unstable (+0.13 1/s: a slosh mode at 8.7 rad/s, near the rigid crossover), which a
  10 s simulation hides.
- **Flexible-mode damping with zeta_s = 0.** The paper reports small negative damping
  (-4e-4..-1.5e-3); this model gives small positive values of the same magnitude. Their size
  matches the quasi-steady aerodynamic damping (qS/u0) int C'_Na phi^2 / (2 omega), which is
  positive for any lateral motion (a section moving along +Z meets the air at a larger local
  angle of attack and is pushed back). The paper's Eq. [32] sign on C_N,eta_dot would make it
  negative; this model keeps the physical sign.
- **The paper's sign convention.** Its flexible results (negative damping at zeta_s = 0, the
  rigid pole rising from 4.9 to 5.1 rad/s with one bending mode, the swivel limit-cycling on
  the 100 deg/s rate limit in Figs. 13-14) follow from taking the section rotation as
  +dphi/dx (in the gyro output, the thrust tilt, the engine torque, the aerodynamic
  incidence and A_FF) with the printed Eq. [32] sign on the modal aerodynamic damping. That is
  Eq. [14]'s phi_d = -sum sigma_i eta_i; the equations using the rotation (Eqs. [31], [35]-[36],
  [49]-[54]) take +sigma_i = -dphi_i/dx instead. With Z down and theta nose-up (Fig. 3) the
  rotation is -dphi/dx, and the physical model gets each
  trend the other way (rigid pole 4.94 -> 4.83 rad/s; no limit cycle). `convention="paper"`
  (ModelConfig and env option) rebuilds the paper's reading: the "paper convention" column
  above. Under it the Fig. 13 swivel touches the rate limit in every second after the first
  (0.53 s on the limit in 10 s, RMS rate 68 deg/s), as in Figs. 13-14; but theta does not
  settle near 2 deg as the paper's does: the limit cycle saturates the loop and theta swings
  by up to 4.6 deg from the command within 10 s (`fig13_conventions.png`). That part of the
  paper's figures this model does not reproduce under either convention.
- **Fig. 12 (about 8 mm at t = 1.2 s).** The largest deflection within the first 1.2 s is
  8.8 mm without sloshing and 9.9 mm with spring-mass sloshing (medians over 20 seeds of
  severe turbulence), 22.9 mm with the lowered-stiffness model, whose softened tank
  sections bend more; at t = 1.2 s itself the deflection has already fallen to 4.8 and
  5.5 mm (16.3 mm with the lowered-stiffness model).
- **Signs.** Section V's printed entries that contradict Section IV's forces are listed in
  `flexlaunch_env/model/statespace.py`; the model follows the forces.
"""


def write_json(result: Reproduction, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(result.summary), indent=2) + "\n")


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _jsonable(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(item) for item in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if math.isfinite(number) else str(number)
    return value


def run_reproduce(out_dir: Path, json_path: Path | None = None, vehicle: Vehicle | None = None) -> Reproduction:
    """Write report.md, reproduce.json (or ``json_path``) and the figures into ``out_dir``."""
    from flexlaunch_env.tools import figures

    vehicle = load_vehicle() if vehicle is None else vehicle
    out_dir.mkdir(parents=True, exist_ok=True)
    result = compute_reproduction(vehicle)
    (out_dir / "report.md").write_text(markdown_report(result))
    write_json(result, json_path if json_path is not None else out_dir / "reproduce.json")
    figures.write_all(vehicle, out_dir)
    figures.table4_sloshing(result.summary, out_dir)
    return result


__all__ = ["Reproduction", "Row", "compute_reproduction", "markdown_report", "run_reproduce", "write_json"]

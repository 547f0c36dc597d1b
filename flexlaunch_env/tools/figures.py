"""PNG figures matching the paper's Figs. 1, 2, 4, 5, 6 and 7, a root locus over Kp, Table 4's
sloshing column against each sloshing model, and Figs. 13-14's case under both sign conventions."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from flexlaunch_env.model import paper_values as paper
from flexlaunch_env.model.analysis import closed_loop_matrix, root_locus_kp
from flexlaunch_env.model.modes import compute_modes
from flexlaunch_env.model.statespace import LinearModel, ModelConfig, build_linear_model
from flexlaunch_env.model.vehicle import Vehicle

KP, KD = paper.PD_RIGID_SERVO["kp"], paper.PD_RIGID_SERVO["kd"]


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover
        raise ImportError("figures need matplotlib: pip install 'flexlaunch[analysis]'") from error
    return plt


def write_all(vehicle: Vehicle, out_dir: Path) -> list[Path]:
    writers = (
        fig1_mass_stiffness,
        fig2_mode_shapes,
        fig4_normal_load,
        fig5_open_loop_eigenvalues,
        fig6_bode_rigid,
        fig7_bode_flexible,
        root_locus_figure,
        fig13_conventions,
    )
    return [writer(vehicle, out_dir) for writer in writers]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def fig1_mass_stiffness(vehicle: Vehicle, out_dir: Path) -> Path:
    plt = _pyplot()
    beam = compute_modes(vehicle, "none").beam
    x = beam.x_nodes_m
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    top.stairs(beam.elements.mass_per_length_kg_m, x, label="distributed")
    for node in np.nonzero(beam.point_mass_kg)[0]:
        top.annotate(f"{beam.point_mass_kg[node]:.0f} kg", (x[node], 0), xytext=(x[node], 1500), arrowprops={"arrowstyle": "->"})
    top.set_ylabel("mass per length (kg/m)")
    top.set_title("Fig. 1: discretised launcher model (t = 63 s)")
    bottom.stairs(beam.elements.ei_n_m2, x)
    bottom.set_ylabel("EI (N m$^2$)")
    bottom.set_xlabel("x from base (m)")
    bottom.plot(x, np.zeros_like(x), "k|", markersize=8, label=f"{x.size} nodes")
    bottom.legend()
    return _save(fig, out_dir / "fig1_mass_stiffness.png")


def fig2_mode_shapes(vehicle: Vehicle, out_dir: Path) -> Path:
    plt = _pyplot()
    modes = compute_modes(vehicle, "none")
    x = np.linspace(0.0, vehicle.length_m, 400)
    phi = modes.phi(x)[:, :4]
    fig, axes = plt.subplots(2, 2, figsize=(9, 5), sharex=True)
    for index, axis in enumerate(axes.ravel()):
        axis.plot(x, phi[:, index] / np.max(np.abs(phi[:, index])))
        axis.axhline(0.0, color="k", linewidth=0.5)
        omega = modes.omega_rad_s[index]
        axis.set_title(f"mode {index + 1}: {omega:.1f} rad/s (paper {paper.BENDING_RAD_S[index]})")
        axis.set_xlabel("x from base (m)")
        axis.set_ylabel("phi_i(x) / max |phi_i|")
    fig.suptitle("Fig. 2: first four normalised bending modes")
    return _save(fig, out_dir / "fig2_mode_shapes.png")


def fig4_normal_load(vehicle: Vehicle, out_dir: Path) -> Path:
    plt = _pyplot()
    model = build_linear_model(ModelConfig(n_bending_modes=0), vehicle)
    x = np.linspace(0.0, vehicle.length_m, 600)
    fig, axis = plt.subplots(figsize=(8, 3.5))
    axis.plot(x, model.distribution(x))
    axis.set_xlabel("x from base (m)")
    axis.set_ylabel("C'$_{N\\alpha}$ (1/(rad m))")
    axis.set_title(
        f"Fig. 4: normal-load distribution, integral {model.aero.cn_alpha:.4f}, decay {model.distribution.decay_length_m:.2f} m"
    )
    return _save(fig, out_dir / "fig4_normal_load.png")


def fig5_open_loop_eigenvalues(vehicle: Vehicle, out_dir: Path) -> Path:
    plt = _pyplot()
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(12, 5))
    cases = (
        ("rigid", ModelConfig(n_bending_modes=0, servo=False), "o"),
        ("+ servo", ModelConfig(n_bending_modes=0), "s"),
        ("+ 4 bending", ModelConfig(n_bending_modes=4), "x"),
    )
    for label, config, marker in cases:
        eigenvalues = np.linalg.eigvals(build_linear_model(config, vehicle).A)
        for axis in (whole, zoom):
            axis.plot(eigenvalues.real, eigenvalues.imag, marker, fillstyle="none", label=label)
    for index, value in enumerate(paper.RIGID_EIGENVALUES):  # Section VI, eigenvalues of A_RR
        zoom.plot(value, 0.0, "+", color="k", markersize=14, label="paper (A_RR)" if index == 0 else None)
    for axis in (whole, zoom):
        axis.axvline(0.0, color="k", linewidth=0.5)
        axis.axhline(0.0, color="k", linewidth=0.5)
        axis.set_xlabel("Re (1/s)")
        axis.set_ylabel("Im (rad/s)")
        axis.legend()
    zoom.set_xlim(-3.0, 3.0)
    zoom.set_ylim(-3.0, 3.0)
    whole.set_title("Fig. 5: uncoupled open-loop eigenvalues, t = 63 s")
    zoom.set_title("zoom on the rigid-body poles (|Re|, |Im| < 3)")
    fig.tight_layout()
    return _save(fig, out_dir / "fig5_open_loop_eigenvalues.png")


def closed_loop_frequency_response(model: LinearModel, outputs: list[str], omega_rad_s: np.ndarray) -> np.ndarray:
    """|G(j omega)| from theta_cmd to each named state under PD, shape (len(outputs), n_omega)."""
    A = closed_loop_matrix(model, KP, KD)
    command = model.B[:, 0] * KP
    rows = np.array([np.eye(model.n_states)[model.index(name)] for name in outputs])
    response = np.array([rows @ np.linalg.solve(1j * w * np.eye(model.n_states) - A, command) for w in omega_rad_s]).T
    return response


DISPLAY_NAMES = {"alpha_rad": "alpha", "theta_rad": "theta", "eps_rad": "eps_T", "eta_bending_1": "eta_1 (bending mode 1)"}


def closed_loop_margins(model: LinearModel, output: str) -> tuple[float, float, float, float]:
    """python-control's ``stability_margins`` of the closed-loop transfer theta_cmd -> ``output``
    under PD, read as if it were a loop transfer (gain margin dB, its frequency, phase margin deg,
    its frequency). These are not stability margins of the loop (``analysis.loop_margins`` gives
    those, broken at the actuator input); they are the paper's apparent reading in Section VI
    (its Figs. 6-7 text quotes "margins" of each response), shown beside its numbers: with one
    bending mode the crossover frequencies match (0.53 against the paper's 0.527 rad/s for eps_T,
    0.53 for eta_1), the gains do not, so the paper's normalisation of each transfer is unknown."""
    import control

    A = closed_loop_matrix(model, KP, KD)
    command = (model.B[:, 0] * KP)[:, None]
    row = np.eye(model.n_states)[model.index(output)][None, :]
    gain, phase, _, w_gain, w_phase, _ = control.stability_margins(control.ss(A, command, row, np.zeros((1, 1))))
    gain_db = 20.0 * math.log10(gain) if gain and math.isfinite(gain) and gain > 0 else math.inf
    return gain_db, float(w_gain), float(phase), float(w_phase)


def _bode(model: LinearModel, outputs: list[str], title: str, path: Path, paper_notes: dict[str, str]) -> Path:
    """Closed-loop gain and phase (wrapped to +/-180 deg) theta_cmd -> each output, each
    output's margins marked at their frequencies, the paper's values beside ours in the legend."""
    plt = _pyplot()
    omega = np.logspace(-2, 3, 800)
    response = closed_loop_frequency_response(model, outputs, omega)
    fig, (gain, phase) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for index, (name, values) in enumerate(zip(outputs, response, strict=True)):
        color = f"C{index}"
        gm_db, gm_w, pm_deg, pm_w = closed_loop_margins(model, name)
        ours = f"Gm {gm_db:.1f} dB at {gm_w:.3g} rad/s, Pm {pm_deg:.1f} deg at {pm_w:.3g} rad/s"
        label = f"{DISPLAY_NAMES.get(name, name)}: {ours}" + (f"\n    paper: {paper_notes[name]}" if name in paper_notes else "")
        gain.semilogx(omega, 20 * np.log10(np.abs(values) + 1e-300), color=color, label=label)
        phase.semilogx(omega, (np.degrees(np.angle(values)) + 180.0) % 360.0 - 180.0, color=color)
        for w, axis in ((gm_w, phase), (pm_w, gain)):
            if math.isfinite(w):
                axis.axvline(w, color=color, linestyle=":", linewidth=1)
    phase.axhline(-180.0, color="k", linewidth=0.5)
    phase.set_ylim(-185.0, 185.0)
    phase.set_yticks([-180, -90, 0, 90, 180])
    gain.axhline(0.0, color="k", linewidth=0.5)
    gain.set_ylabel("gain (dB)")
    phase.set_ylabel("phase (deg, wrapped)")
    phase.set_xlabel(
        "frequency (rad/s); dotted: each response's crossovers ('margins' of the closed-loop transfer, the paper's reading)"
    )
    gain.legend(fontsize=8, loc="lower left")
    gain.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def fig6_bode_rigid(vehicle: Vehicle, out_dir: Path) -> Path:
    model = build_linear_model(ModelConfig(n_bending_modes=0), vehicle)
    title = f"Fig. 6: closed loop theta_cmd -> alpha, theta, eps_T (rigid + servo, Kp = {KP}, Kd = {KD} s)"
    theta, eps = paper.THETA_GAIN_MARGIN, paper.EPS_MARGINS
    notes = {
        "theta_rad": f"Gm {theta['gain_margin_db']} dB at {theta['frequency_rad_s']} rad/s, Pm infinite",
        "eps_rad": f"Gm {eps['gain_margin_db']} dB at {eps['gain_frequency_rad_s']} rad/s,"
        f" Pm {eps['phase_margin_deg']} deg at {eps['phase_frequency_rad_s']} rad/s",
    }
    return _bode(model, ["alpha_rad", "theta_rad", "eps_rad"], title, out_dir / "fig6_bode_rigid.png", notes)


def fig7_bode_flexible(vehicle: Vehicle, out_dir: Path) -> Path:
    model = build_linear_model(ModelConfig(n_bending_modes=1), vehicle)
    title = "Fig. 7: closed loop with bending mode 1 (zeta_s = 0.015)"
    eps, eta = paper.FLEX_EPS_MARGINS, paper.FLEX_ETA_MARGINS
    notes = {
        name: f"Gm {item['gain_margin_db']} dB at {item['gain_frequency_rad_s']} rad/s,"
        f" Pm {item['phase_margin_deg']} deg at {item['phase_frequency_rad_s']} rad/s"
        for name, item in (("eps_rad", eps), ("eta_bending_1", eta))
    }
    outputs = ["alpha_rad", "theta_rad", "eps_rad", "eta_bending_1"]
    return _bode(model, outputs, title, out_dir / "fig7_bode_flexible.png", notes)


def _branches(locus: np.ndarray) -> np.ndarray:
    """Poles (n_gains, n_poles) reordered so each column follows one branch: each gain's poles
    matched to the previous gain's by the least total distance (scipy's assignment)."""
    from scipy.optimize import linear_sum_assignment

    ordered = np.array(locus, dtype=complex)
    for row in range(1, ordered.shape[0]):
        cost = np.abs(ordered[row - 1][:, None] - ordered[row][None, :])
        _, columns = linear_sum_assignment(cost)
        ordered[row] = ordered[row][columns]
    return ordered


def root_locus_figure(vehicle: Vehicle, out_dir: Path) -> Path:
    plt = _pyplot()
    model = build_linear_model(ModelConfig(n_bending_modes=0, servo=False), vehicle)
    kp = np.linspace(0.0, 10.0, 1001)
    marked = (0.5, 1.0, 2.8, 5.0, 10.0)
    fig, axis = plt.subplots(figsize=(8, 6))
    for index, kd in enumerate((0.0, paper.PD_RIGID_IDEAL["kd"])):
        color = f"C{index}"
        locus = root_locus_kp(model, kp, kd)  # (n_kp, n_poles)
        ordered = _branches(locus)
        for branch in range(ordered.shape[1]):
            axis.plot(
                ordered[:, branch].real,
                ordered[:, branch].imag,
                "-",
                color=color,
                linewidth=1.5,
                label=f"Kd = {kd} s, Kp 0 to 10" if branch == 0 else None,
            )
        axis.plot(ordered[0].real, ordered[0].imag, "x", color=color, markersize=9)  # Kp = 0: open loop
        for value in marked:
            row = int(np.argmin(np.abs(kp - value)))
            axis.plot(ordered[row].real, ordered[row].imag, "o", color=color, markersize=4)
            for pole in ordered[row]:
                if pole.imag >= 0.0:
                    axis.annotate(
                        f"{value:g}", (pole.real, pole.imag), textcoords="offset points", xytext=(4, 4), fontsize=7, color=color
                    )
    axis.axvline(0.0, color="k", linewidth=0.5)
    axis.axhline(0.0, color="k", linewidth=0.5)
    axis.set_xlabel("Re (1/s)")
    axis.set_ylabel("Im (rad/s)")
    axis.set_title("Root locus over Kp, rigid body, ideal actuator (x: Kp = 0; dots labelled with Kp)")
    axis.legend()
    return _save(fig, out_dir / "root_locus_kp.png")


def table4_sloshing(summary: dict[str, Any], out_dir: Path) -> Path:
    """Table 4's sloshing column against each sloshing model (``reproduce`` summary), log scale."""
    plt = _pyplot()
    gap = summary["sloshing_rms_residual"]
    models = {
        "Table 4 (paper)": (paper.SLOSHING_MODES_RAD_S, "k", "s", None),
        "spring-mass (default)": (summary["mechanical_sloshing_column_rad_s"], "C0", "o", gap["mechanical"]),
        "paper's method, factor for 7.0 rad/s": (summary["sloshing_modes_rad_s"], "C1", "v", gap["paper"]),
        "paper's method, refit to all six": (summary["sloshing_refit_rad_s"], "C2", "^", gap["paper_refit"]),
    }
    fig, axis = plt.subplots(figsize=(8, 4))
    for offset, (label, (values, colour, marker, rms_gap)) in enumerate(models.items()):
        rms = "" if rms_gap is None else f" (RMS {100 * rms_gap:.0f} %)"
        axis.scatter(np.arange(1, 7) + 0.12 * (offset - 1.5), values, color=colour, marker=marker, label=label + rms)
    axis.set_yscale("log")
    axis.set_xticks(range(1, 7))
    axis.set_xlabel("mode of Table 4's sloshing column")
    axis.set_ylabel("omega (rad/s)")
    axis.set_title("Table 4 with sloshing: the paper's frequencies and each sloshing model")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8)
    return _save(fig, out_dir / "table4_sloshing_modes.png")


def fig13_conventions(vehicle: Vehicle, out_dir: Path) -> Path:
    """Figs. 13-14's case (gyros, no sloshing, no turbulence) under both sign conventions:
    pitch angle and swivel rate against time, the rate limit dashed."""
    from flexlaunch_env.tools.reproduce import fly_paper_pd

    plt = _pyplot()
    fig, (pitch, rate) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for convention, colour in (("physical", "C0"), ("paper", "C3")):
        trace = fly_paper_pd(vehicle, [0], preset="fig13_calm", convention=convention)
        time_s = trace["time_s"][:, 0]
        label = f'convention="{convention}"'
        pitch.plot(time_s, np.degrees(trace["theta_rad"][:, 0]), color=colour, label=label)
        rate.plot(time_s, np.degrees(trace["eps_dot_rad_s"][:, 0]), color=colour, linewidth=0.8, label=label)
    limit_deg_s = np.degrees(vehicle.engine.max_deflection_rate_rad_s)
    for sign in (1.0, -1.0):
        rate.axhline(sign * limit_deg_s, color="k", linestyle="--", linewidth=0.8)
    pitch.set_ylabel("theta (deg)")
    rate.set_ylabel("swivel rate (deg/s)")
    rate.set_xlabel("t (s)")
    pitch.legend()
    pitch.set_title("Figs. 13-14 case: PD 2.8/0.9 s, gyros at the vehicle file's station, 2 deg step")
    return _save(fig, out_dir / "fig13_conventions.png")

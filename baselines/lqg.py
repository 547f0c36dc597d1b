"""A model-based baseline: LQG with integral action and anti-windup, on the env's nominal model.

Design (discrete, at the env's control period; ``for_env`` reads everything from the env):
- Plant: the exact ZOH of the nominal linear model (``simulator.DiscreteLauncher.phi, gamma``:
  the servo, bending and sloshing states included), input eps_cmd, disturbance alpha_turb,
  outputs theta_meas and q_meas (Eqs. [53]-[54]: the gyros see the bending).
- LQR (``control.dlqr``) on the state augmented with the integral of the pitch error z and the
  previous command u_prev, on the cost of the RL reward (``config.RewardWeights``) per step:
  w_track (e / e_ref)^2 + w_effort a^2 + w_rate (a - a_prev)^2 + w_actuator (I_e eps_ddot / M_ref)^2
  with a = u / eps_max, plus (z / (e_ref T_i))^2 for the integral. The load term is left out:
  the load fraction is a maximum over stations, not a quadratic form.
- Kalman filter (``control.dlqe``), current form: the gust enters through the alpha_turb column
  with the env's sigma_w / u0 (Section VI), plus a small process noise on every state, which
  keeps the filter from trusting the model's lightly damped modes too far (the robustness knob);
  the measurement noise is the env's sensor noise, with a floor.
- Anti-windup: the command is held inside the deflection limit and the rate limit (per control
  period), the filter is told the command actually sent, and the integral stops while the
  command is limited (conditional integration).

What it observes: the sensed observation (theta_meas from the error and the command, q_meas),
its own previous command, and the nominal linear model of the env it flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexlaunch_env.model.layout import EPS_DDOT, THETA, SensedObservation


def rows_times(rows: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """rows @ matrix, each row summed in the same order whatever the number of rows (numpy's
    einsum loop, not BLAS, whose blocking changes a row's last bits with the batch size): a
    Monte Carlo flight must not depend on the chunk it flies in."""
    return np.einsum("ij,j...->i...", rows, matrix, optimize=False)


THETA_ERROR, Q_MEAS, THETA_CMD = (
    SensedObservation.THETA_ERROR_RAD,
    SensedObservation.Q_MEAS_RAD_S,
    SensedObservation.THETA_CMD_RAD,
)


@dataclass(frozen=True)
class LQGDesign:
    """The tuning knobs beyond the reward's weights."""

    integral_time_s: float = 4.0  # T_i: the integral's weight is (z / (e_ref T_i))^2
    tracking_scale: float = 1.0  # multiplies w_track
    process_noise_rad: float = 1e-3  # per-state process noise (per step, in state units) of the filter
    sensor_noise_floor_rad: float = 1e-3  # measurement noise of the filter, at least this
    command_rate_fraction: float = 1.0  # the command's rate limit as a fraction of the servo's
    reference_rate_deg_s: float = 2.0  # the reference the law tracks moves towards theta_cmd at most this fast
    recovery_rad: float = 0.0  # loop-transfer recovery: a fictitious noise of this size on eps_cmd (rad per step)
    uncertain_below_rad_s: float = 20.0  # modes below this (sloshing; the paper's lowered-stiffness mode) ...
    uncertain_noise_rad: float = 100.0  # ... get this process noise: their frequency moves with the flight point


@dataclass(frozen=True)
class LQGGains:
    """The bound controller's matrices (``LQGController.for_env``)."""

    phi: np.ndarray  # (n, n) plant transition
    gamma_u: np.ndarray  # (n,) plant input column (eps_cmd)
    output: np.ndarray  # (2, n) C: (theta_meas, q_meas)
    filter_gain: np.ndarray  # (n, 2) current-form Kalman gain M
    state_gain: np.ndarray  # (n,) K_x
    integral_gain: float  # K_z
    previous_gain: float  # K_u (on u_prev)
    dt_s: float
    max_deflection_rad: float
    max_step_rad: float  # the command's largest change per control period
    max_reference_step_rad: float  # the reference's largest change per control period (reference governor)


@dataclass(frozen=True)
class LQGController:
    """LQG with integral action, SB3's ``predict`` signature; ``state`` carries each env's
    estimate, integral, previous command and reference, (n_env, n + 3)."""

    design: LQGDesign = LQGDesign()
    gains: LQGGains | None = None
    name: str = "LQG (integral, anti-windup)"
    observes: str = "sensed pitch and rate, its previous command; the nominal linear model, limits and gust level"

    def for_env(self, env: Any) -> LQGController:
        """Gains for the env's nominal model, limits, control period, turbulence and reward."""
        from flexlaunch_env.sim.threads import one_blas_thread

        core = env.unwrapped.core
        with one_blas_thread():
            return replace(self, gains=design_gains(core, self.design))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        gains = self.gains
        if gains is None:
            raise ValueError("LQGController is not bound to an env: fly controller.for_env(env) (or bind_controller)")
        obs = np.asarray(observation, dtype=np.float64)
        batch = obs.reshape(-1, obs.shape[-1])
        n_env, n = batch.shape[0], gains.phi.shape[0]
        memory = np.zeros((n_env, n + 3)) if state is None else np.array(state, dtype=np.float64)
        if episode_start is not None:  # a new episode: estimate, integral, command and reference from zero
            memory[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        predicted, integral, previous, reference = memory[:, :n], memory[:, n], memory[:, n + 1], memory[:, n + 2]
        theta_cmd = batch[:, THETA_CMD]
        measured = np.column_stack([theta_cmd - batch[:, THETA_ERROR], batch[:, Q_MEAS]])
        # Row-wise products (rows_times): a row's result must not depend on the batch (BLAS's does, in the last bits).
        estimate = predicted + rows_times(measured - rows_times(predicted, gains.output.T), gains.filter_gain.T)  # current form
        # Reference governor: the law tracks a reference that follows theta_cmd at a bounded rate,
        # so a large step does not saturate the actuator for long (an unstable airframe is lost so).
        reference = reference + np.clip(theta_cmd - reference, -gains.max_reference_step_rad, gains.max_reference_step_rad)
        error_state = estimate.copy()
        error_state[:, THETA] -= reference
        wanted = -(rows_times(error_state, gains.state_gain) + gains.integral_gain * integral + gains.previous_gain * previous)
        sent = np.clip(wanted, previous - gains.max_step_rad, previous + gains.max_step_rad)
        sent = np.clip(sent, -gains.max_deflection_rad, gains.max_deflection_rad)
        limited = np.abs(sent - wanted) > 1e-12 * gains.max_deflection_rad
        integral = np.where(limited, integral, integral + gains.dt_s * (reference - estimate[:, THETA]))
        memory = np.column_stack([rows_times(estimate, gains.phi.T) + sent[:, None] * gains.gamma_u, integral, sent, reference])
        action = (sent / gains.max_deflection_rad).astype(np.float32)[:, None]
        return (action[0] if obs.ndim == 1 else action), memory


def design_gains(core: Any, design: LQGDesign) -> LQGGains:
    """LQR and Kalman gains on the core's nominal model (member 0), as the module describes."""
    import control

    simulator, model = core.simulator, core.model
    settings = core.control_settings
    weights = core.config.task.reward
    dt, eps_max = settings.dt_s, settings.action_scale_rad
    phi, gamma = simulator.phi, simulator.gamma
    n = phi.shape[0]
    gamma_u, gamma_w = gamma[:, 0], gamma[:, 1]
    # Augmented regulator state (x, z, u_prev); z_{k+1} = z_k + dt (theta_cmd - theta_k) with theta_cmd = 0.
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = phi
    A[n, THETA], A[n, n] = -dt, 1.0
    B = np.zeros((n + 2, 1))
    B[:n, 0], B[n + 1, 0] = gamma_u, 1.0
    Q = np.zeros((n + 2, n + 2))
    Q[THETA, THETA] = design.tracking_scale * weights.tracking / weights.error_reference_rad**2
    Q[n, n] = 1.0 / (weights.error_reference_rad * design.integral_time_s) ** 2
    inertia = core.loads.engine_inertia_kg_m2
    Q[EPS_DDOT, EPS_DDOT] = weights.actuator * (inertia / weights.actuator_moment_reference_n_m) ** 2
    rate = weights.rate / eps_max**2  # w_rate (u - u_prev)^2 / eps_max^2
    Q[n + 1, n + 1] = rate
    R = np.array([[weights.effort / eps_max**2 + rate]])
    N = np.zeros((n + 2, 1))
    N[n + 1, 0] = -rate
    K, _, _ = control.dlqr(A, B, Q, R, N)
    K = np.asarray(K)[0]
    # Kalman filter: the gust through alpha_turb, a small noise on every state, the sensors.
    sigma_alpha = core.sigma_w_m_s / core.vehicle.flight.velocity_m_s
    G = np.column_stack([gamma_w, gamma_u, np.eye(n)])  # gust, recovery noise at the input, every state
    modal = np.full(n, design.process_noise_rad)
    uncertain = model.modes.omega_rad_s < design.uncertain_below_rad_s
    modal[model.modal_slice] = np.repeat(np.where(uncertain, design.uncertain_noise_rad, design.process_noise_rad), 2)
    QN = np.diag([max(sigma_alpha, 1e-6) ** 2, design.recovery_rad**2, *(modal**2)])
    noise_covariance = G @ QN @ G.T
    noise_covariance = 0.5 * (noise_covariance + noise_covariance.T)  # symmetric to round-off, as dlqe checks
    plant = core.config.plant
    floor = design.sensor_noise_floor_rad
    RN = np.diag([max(plant.sensor_angle_noise_rad, floor) ** 2, max(plant.sensor_rate_noise_rad_s, floor) ** 2])
    C = model.C
    _, P, _ = control.dlqe(phi, np.eye(n), C, noise_covariance, RN)
    P = np.asarray(P)
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)  # current-form gain: x[k|k] = x[k|k-1] + M (y - C x[k|k-1])
    return LQGGains(
        phi=phi,
        gamma_u=gamma_u,
        output=C,
        filter_gain=M,
        state_gain=K[:n],
        integral_gain=float(K[n]),
        previous_gain=float(K[n + 1]),
        dt_s=dt,
        max_deflection_rad=eps_max,
        max_step_rad=design.command_rate_fraction * settings.max_rate_rad_s * dt,
        max_reference_step_rad=math.radians(design.reference_rate_deg_s) * dt,
    )


def broken_loop(
    gains: LQGGains, phi_p: np.ndarray, gamma_p: np.ndarray, output_p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The loop of the controller with a plant (phi_p, gamma_p: its eps_cmd column, output_p: its
    C), regulating to theta_cmd = 0, broken at the actuator input: on the state (x_plant,
    x_predicted, z, u_prev), x+ = A x + b v with the plant driven by v, and the controller's
    command u = c x (its estimator and u_prev told its own command). Unlimited."""
    n_p, n = phi_p.shape[0], gains.phi.shape[0]
    M, C = gains.filter_gain, gains.output
    # estimate = M C_p x_p + (I - M C) predicted;  u = -(K_x estimate + K_z z + K_u u_prev)
    estimate = np.hstack([M @ output_p, np.eye(n) - M @ C, np.zeros((n, 2))])
    command = -(gains.state_gain @ estimate)
    command[n_p + n] -= gains.integral_gain
    command[n_p + n + 1] -= gains.previous_gain
    size = n_p + n + 2
    A = np.zeros((size, size))
    A[:n_p, :n_p] = phi_p
    A[n_p : n_p + n] = gains.phi @ estimate + np.outer(gains.gamma_u, command)
    A[n_p + n] = -gains.dt_s * estimate[THETA]
    A[n_p + n, n_p + n] += 1.0
    A[n_p + n + 1] = command
    b = np.zeros(size)
    b[:n_p] = gamma_p
    return A, b, command


def closed_loop_spectral_radius(gains: LQGGains, phi_p: np.ndarray, gamma_p: np.ndarray, output_p: np.ndarray) -> float:
    """Largest eigenvalue magnitude of the closed loop (v = u): below 1, the linear loop is stable."""
    A, b, command = broken_loop(gains, phi_p, gamma_p, output_p)
    return float(np.max(np.abs(np.linalg.eigvals(A + np.outer(b, command)))))


@dataclass(frozen=True)
class InputMargins:
    """Margins of the loop broken at the actuator input (the sampled loop, dense frequency sweep)."""

    gain_margin_db: float  # the smallest gain increase to instability (inf: none)
    gain_reduction_margin_db: float  # the smallest gain decrease to instability (-inf: none)
    phase_margin_deg: float
    disk_margin: float  # alpha of the symmetric disk margin, 2 / max |S - T|
    disk_gain_margin_db: float  # the disk's gain margin, 20 log10((1 + alpha/2) / (1 - alpha/2))
    disk_phase_margin_deg: float  # 2 atan(alpha / 2)


def input_loop_response(
    gains: LQGGains, phi_p: np.ndarray, gamma_p: np.ndarray, output_p: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """L(e^{j w dt}) at the actuator input, L = -u / v (``broken_loop``): 1 + L = 0 closes the loop."""
    A, b, command = broken_loop(gains, phi_p, gamma_p, output_p)
    eigenvalues, vectors = np.linalg.eig(A)
    left, right = command @ vectors, np.linalg.solve(vectors, b)
    z = np.exp(1j * omega * gains.dt_s)
    return -((left * right)[None, :] / (z[:, None] - eigenvalues[None, :])).sum(axis=1)


def input_margins(
    gains: LQGGains, phi_p: np.ndarray, gamma_p: np.ndarray, output_p: np.ndarray, points: int = 4000
) -> InputMargins:
    omega = np.geomspace(1e-3, math.pi / gains.dt_s * 0.999, points)
    loop = input_loop_response(gains, phi_p, gamma_p, output_p, omega)
    magnitude_db = 20 * np.log10(np.abs(loop))
    phase = np.unwrap(np.angle(loop))
    phase_cross = np.nonzero(np.diff(np.floor((phase + np.pi) / (2 * np.pi))) != 0)[0]
    margins = [-magnitude_db[i] for i in phase_cross]
    upper = min([m for m in margins if m > 0], default=math.inf)
    lower = max([m for m in margins if m < 0], default=-math.inf)
    gain_cross = np.nonzero(np.diff(np.sign(magnitude_db)) != 0)[0]
    phase_margins = []
    for i in gain_cross:
        wrapped = (math.degrees(phase[i]) + 180.0) % 360.0
        phase_margins.append(min(wrapped, 360.0 - wrapped))
    sensitivity = 1.0 / (1.0 + loop)
    complementary = loop / (1.0 + loop)
    alpha = 2.0 / float(np.max(np.abs(sensitivity - complementary)))
    half = min(alpha / 2.0, 0.999999)
    return InputMargins(
        gain_margin_db=upper,
        gain_reduction_margin_db=lower,
        phase_margin_deg=min(phase_margins, default=math.inf),
        disk_margin=alpha,
        disk_gain_margin_db=20 * math.log10((1 + half) / (1 - half)),
        disk_phase_margin_deg=math.degrees(2 * math.atan(alpha / 2)),
    )

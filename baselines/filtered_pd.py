"""PD with bending filters on the gyro signals, designed on the linear model.

    eps_cmd = F(s) [Kp (theta_cmd - theta_meas) - Kd q_meas]

F(s) = a second-order section at the first bending mode (a notch when zeta_z < zeta_p, a
phase-shaping bump otherwise; the design search decides) times a 2nd-order low-pass for the
higher modes,

    N(s) = (s^2 + 2 zeta_z w_n s + w_n^2) / (s^2 + 2 zeta_p w_n s + w_n^2),
    L(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2),

implemented in discrete time by the bilinear transform with prewarping at w_n (Franklin,
Powell & Workman, Digital Control, Sec. 6.3), at the env's control rate. Margins are
computed on the sampled loop: exact-ZOH plant (the env's own discretisation) times the
discrete filter and gains, broken at the actuator input (``design_margins``). The launch
vehicle requirements (Section VI, after Seifert & Brown): rigid gain margin >= 6 dB, phase
margin >= 30 deg; each bending mode gain-stabilised (|L| <= -6 dB around it) or
phase-stabilised (phase margin >= 40 deg at its crossings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.signal

from baselines.pd import Q_MEAS, THETA_ERROR, _bound_scale


@dataclass(frozen=True)
class FilterDesign:
    """Gains and filters; defaults from ``baselines.design.search()`` (seed 0, 240 samples), rounded,
    run on the FlexLaunch-v0 model. On v1 (slosh under the specific force) the same search
    prefers Kp = 1.5, Kd = 0.56 s, which holds the ideal-sensor spring-mass slosh case with a
    1.7 deg phase margin at the cost of every other case's margins (rigid phase margin below
    30 deg in all six); the v0 design is kept, and it meets the rules in three of the six
    design cases (see ``tests/test_baselines.py``). Retuning is issue #14's."""

    kp: float = 2.14
    kd_s: float = 0.842
    notch_rad_s: float = 37.2
    notch_zero_damping: float = 0.227
    notch_pole_damping: float = 0.2
    lowpass_rad_s: float = 117.0
    lowpass_damping: float = 0.607
    dt_s: float = 0.01

    def continuous_filter(self) -> tuple[np.ndarray, np.ndarray]:
        w_n, w_f = self.notch_rad_s, self.lowpass_rad_s
        notch_num = np.array([1.0, 2 * self.notch_zero_damping * w_n, w_n**2])
        notch_den = np.array([1.0, 2 * self.notch_pole_damping * w_n, w_n**2])
        low_num = np.array([w_f**2])
        low_den = np.array([1.0, 2 * self.lowpass_damping * w_f, w_f**2])
        return np.polymul(notch_num, low_num), np.polymul(notch_den, low_den)

    def discrete_filter(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of F(z), bilinear with prewarping at the notch frequency."""
        numerator, denominator = self.continuous_filter()
        A, B, C, D = scipy.signal.tf2ss(numerator, denominator)
        # Prewarping: Tustin maps w_a = (2/dt) tan(w_d dt/2), so the analog section goes to
        # k w_n, k = tan(w_n dt/2) (2/dt) / w_n; F(s/k) is realised by (k A, k B, C, D).
        k = (2.0 / self.dt_s) * math.tan(self.notch_rad_s * self.dt_s / 2.0) / self.notch_rad_s
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A * k, B * k, C, D), self.dt_s, method="bilinear")
        return Ad, Bd, Cd, Dd


@dataclass
class FilteredPDController:
    """PD + notch + low-pass with SB3's ``predict``; ``state`` holds the filter states (n, n_f)."""

    design: FilterDesign = field(default_factory=FilterDesign)
    max_deflection_rad: float | None = None  # the env's action scale, set by for_env
    name: str = "filtered PD (bending filter + low-pass)"
    observes: str = "sensed pitch error and rate, filtered"

    def __post_init__(self) -> None:
        self._A, self._B, self._C, self._D = self.design.discrete_filter()

    def for_env(self, env: Any) -> FilteredPDController:
        """The same design discretised at the env's control period and scaled to its action."""
        settings = env.unwrapped.control_settings
        return replace(self, design=replace(self.design, dt_s=settings.dt_s), max_deflection_rad=settings.action_scale_rad)

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        scale = _bound_scale(self)
        obs = np.asarray(observation, dtype=np.float64)
        batch = obs.reshape(-1, obs.shape[-1])
        n_filter = self._A.shape[0]
        if state is None:
            state = np.zeros((batch.shape[0], n_filter))
        else:
            state = np.array(state, dtype=np.float64)
            if episode_start is not None:
                state[np.asarray(episode_start, dtype=bool)] = 0.0
        raw = self.design.kp * batch[:, THETA_ERROR] - self.design.kd_s * batch[:, Q_MEAS]
        filtered = state @ self._C.T[:, 0] + self._D[0, 0] * raw
        state = state @ self._A.T + raw[:, None] * self._B[:, 0]
        action = np.clip(filtered / scale, -1.0, 1.0).astype(np.float32)[:, None]
        return (action[0] if obs.ndim == 1 else action), state


# --------------------------------------------------------------------------------------
# Margins on the sampled loop


@dataclass(frozen=True)
class LoopMargins:
    """Margins of L(z) broken at the actuator input; bending entries per mode in model order."""

    closed_loop_stable: bool
    rigid_upper_gain_margin_db: float
    rigid_lower_gain_margin_db: float
    rigid_phase_margin_deg: float
    rigid_crossover_rad_s: float
    bending_peak_gain_db: tuple[float, ...]
    bending_phase_margin_deg: tuple[float, ...]
    bending_frequency_rad_s: tuple[float, ...]

    def bending_ok(self) -> tuple[bool, ...]:
        """Gain-stabilised (peak <= -6 dB) or phase-stabilised (crossings with >= 40 deg)."""
        return tuple(
            gain <= -6.0 or (gain > 0.0 and phase >= 40.0)
            for gain, phase in zip(self.bending_peak_gain_db, self.bending_phase_margin_deg, strict=True)
        )

    def meets_requirements(self) -> bool:
        return (
            self.closed_loop_stable
            and self.rigid_upper_gain_margin_db >= 6.0
            and self.rigid_lower_gain_margin_db <= -6.0
            and self.rigid_phase_margin_deg >= 30.0
            and all(self.bending_ok())
        )


RIGID_BAND_RAD_S = 20.0  # crossings below this belong to the rigid-body loop


def sampled_loop(model: Any, kp: float, kd_s: float, filter_abcd: tuple | None, dt_s: float) -> tuple[np.ndarray, ...]:
    """(Phi, Gamma, H, J) of L(z) = filter * [Kp, Kd] C (zI - Phi_p)^-1 Gamma_p as one state space."""
    from flexlaunch_env.sim.simulator import zoh

    phi_p, gamma_p = zoh(model.A, model.B[:, :1], dt_s)
    output_p = np.array([[kp, kd_s]]) @ model.C
    if filter_abcd is None:
        return phi_p, gamma_p, output_p, np.zeros((1, 1))
    A_f, B_f, C_f, D_f = filter_abcd
    n_p, n_f = phi_p.shape[0], A_f.shape[0]
    phi = np.block([[phi_p, np.zeros((n_p, n_f))], [B_f @ output_p, A_f]])
    gamma = np.vstack([gamma_p, np.zeros((n_f, 1))])
    output = np.hstack([D_f @ output_p, C_f])
    return phi, gamma, output, np.zeros((1, 1))


def loop_frequency_response(
    model: Any, kp: float, kd_s: float, filter_abcd: tuple | None, dt_s: float, omega: np.ndarray
) -> np.ndarray:
    """L(e^{j w dt}) of the sampled loop by modal decomposition, shape (len(omega),)."""
    phi, gamma, output, _ = sampled_loop(model, kp, kd_s, filter_abcd, dt_s)
    eigenvalues, vectors = np.linalg.eig(phi)
    left = (output @ vectors)[0]
    right = np.linalg.solve(vectors, gamma)[:, 0]
    z = np.exp(1j * omega * dt_s)
    return ((left * right)[None, :] / (z[:, None] - eigenvalues[None, :])).sum(axis=1)


def closed_loop_is_stable(model: Any, kp: float, kd_s: float, filter_abcd: tuple | None, dt_s: float) -> bool:
    """Negative feedback u = -L-output: eigenvalues of Phi - Gamma H inside the unit circle."""
    phi, gamma, output, _ = sampled_loop(model, kp, kd_s, filter_abcd, dt_s)
    return bool(np.max(np.abs(np.linalg.eigvals(phi - gamma @ output))) < 1.0)


def design_margins(model: Any, kp: float, kd_s: float, filter_abcd: tuple | None, dt_s: float) -> LoopMargins:
    """Closed-loop stability, rigid margins and per-bending-mode margins of the sampled loop."""
    nyquist = math.pi / dt_s
    omega = np.geomspace(0.05, nyquist * 0.999, 6000)
    response = loop_frequency_response(model, kp, kd_s, filter_abcd, dt_s, omega)
    gain_db = 20 * np.log10(np.abs(response))
    phase = np.unwrap(np.angle(response))
    rigid = omega < RIGID_BAND_RAD_S
    phase_cross = np.nonzero(np.diff(np.floor((phase + np.pi) / (2 * np.pi))) != 0)[0]
    margins_db = [-gain_db[i] for i in phase_cross if rigid[i]]
    upper = min([m for m in margins_db if m > 0], default=math.inf)
    lower = max([m for m in margins_db if m < 0], default=-math.inf)
    gain_cross = np.nonzero(np.diff(np.sign(gain_db)) != 0)[0]
    rigid_gain_cross = [i for i in gain_cross if rigid[i]]
    phase_margins = [_phase_margin_deg(phase[i]) for i in rigid_gain_cross]
    pm = min(phase_margins, default=math.inf)
    crossover = float(omega[rigid_gain_cross[int(np.argmin(phase_margins))]]) if phase_margins else math.nan
    peaks, bending_pm, freqs = [], [], []
    for omega_i, kind in zip(model.modes.omega_rad_s, model.modes.kinds, strict=True):
        if kind != "bending":
            continue
        aliased = abs(((omega_i + nyquist) % (2 * nyquist)) - nyquist)
        band = (omega > 0.8 * aliased) & (omega < 1.2 * aliased)
        freqs.append(float(omega_i))
        peaks.append(float(gain_db[band].max()) if band.any() else -math.inf)
        crossings = [i for i in gain_cross if band[i]]
        bending_pm.append(min((_phase_margin_deg(phase[i]) for i in crossings), default=math.inf))
    stable = closed_loop_is_stable(model, kp, kd_s, filter_abcd, dt_s)
    return LoopMargins(stable, upper, lower, pm, crossover, tuple(peaks), tuple(bending_pm), tuple(freqs))


def _phase_margin_deg(phase_rad: float) -> float:
    """Distance of the loop phase from -180 deg (mod 360), in degrees, in [0, 180]."""
    wrapped = (math.degrees(phase_rad) + 180.0) % 360.0
    return min(wrapped, 360.0 - wrapped)

"""Numbers Mooij & Gransden (2016) report, with where each comes from. For comparison only."""

from __future__ import annotations

MASS_KG = 20762.0  # Section III
X_CM_M = 12.09  # Section III (Section IV's L_e = 9.8034 m with x_g = 2.2 m implies 12.0034 m)
IYY_KG_M2 = 8.024e5  # Section III
THRUST_ARM_M = 9.8034  # Section IV, L_e

BENDING_RAD_S = (42.4, 126.7, 281.6, 408.7)  # Table 4, no sloshing
SLOSHING_MODES_RAD_S = (7.0, 7.5, 45.7, 127.6, 329.4, 426.0)  # Table 4, sloshing column

RIGID_EIGENVALUES = (-2.1288, 1.9811, 0.0175)  # Section VI, eigenvalues of A_RR
MIN_KP_WITHOUT_KD = 1.86  # Section VI, root locus with Kd = 0

PD_RIGID_IDEAL = {"kp": 4.0, "kd": 1.2, "omega_rad_s": 4.7, "zeta": 0.83, "drift_eigenvalue": -0.097}
SERVO_OPEN_LOOP = {"omega_rad_s": 36.3, "zeta": 0.57}
PD_RIGID_SERVO_HIGH_GAIN = {"kp": 4.0, "kd": 1.2, "omega_rad_s": 9.4, "zeta": 0.73}
PD_RIGID_SERVO = {
    "kp": 2.8,
    "kd": 0.9,
    "omega_rad_s": 4.9,
    "zeta": 0.75,
    "engine_omega_rad_s": 37.1,
    "engine_zeta": 0.64,
    "drift_eigenvalue": -0.108,
}
# Section VI, rigid + servo, Kp = 2.8, Kd = 0.9: theta loop and eps_T loop margins.
THETA_GAIN_MARGIN = {"gain_margin_db": 20.1, "frequency_rad_s": 9.52}
EPS_MARGINS = {"gain_margin_db": 13.2, "gain_frequency_rad_s": 22.9, "phase_margin_deg": 91.1, "phase_frequency_rad_s": 8.94}

# Section VI, with one bending mode: eps_T loop margins.
FLEX_EPS_MARGINS = {
    "gain_margin_db": 9.91,
    "gain_frequency_rad_s": 0.527,
    "phase_margin_deg": -84.1,
    "phase_frequency_rad_s": 3.51,
}
# Section VI, with one bending mode: the bending mode's "margins" (the paper gives margins of
# each closed-loop response theta_cmd -> x, Figs. 6-7's text).
FLEX_ETA_MARGINS = {
    "gain_margin_db": -5.6,
    "gain_frequency_rad_s": 0.53,
    "phase_margin_deg": 71.7,
    "phase_frequency_rad_s": 0.064,
}
ONE_MODE = {"omega_rad_s": 42.2, "zeta_undamped": -6.63e-4, "zeta_damped": 1.44e-2, "rigid_omega_rad_s": 5.1, "rigid_zeta": 0.76}
PD_FLEX_ZETA_UNDAMPED = (-6.50e-4, -1.50e-3, -3.73e-4, -5.84e-4)  # Section VI, 4 modes, zeta_s = 0
PD_FLEX_ZETA_DAMPED = (1.44e-2, 1.35e-2, 1.46e-2, 1.44e-2)  # Section VI, 4 modes, zeta_s = 0.015

PEAK_DEFLECTION_M = 0.008  # Fig. 12: about 8 mm at t = 1.2 s

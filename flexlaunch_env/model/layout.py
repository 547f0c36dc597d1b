"""The one definition of the state vector's and the output row's layouts (no gymnasium, no numba).

State vector (Section V, the paper's order): alpha, theta, q; with the servo the engine states
eps_ddot, eps_dot, eps; then one (eta_dot_i, eta_i) pair per elastic mode, slosh modes first.
Every module takes its indices from here (``statespace``, ``simulator``, ``loads``, ``core``,
``kernel``), so the layout cannot drift between them. The output row of a batch step (one per
env) is ``Output``: the physical signals, then the reward and the episode-end flags.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

RIGID_STATES = ("alpha_rad", "theta_rad", "q_rad_s")
ENGINE_STATES = ("eps_ddot_rad_s2", "eps_dot_rad_s", "eps_rad")
INPUTS = ("eps_cmd_rad", "alpha_turb_rad")
SENSOR_OUTPUTS = ("theta_meas_rad", "q_meas_rad_s")

ALPHA, THETA, Q = (RIGID_STATES.index(name) for name in ("alpha_rad", "theta_rad", "q_rad_s"))
# Servo states (the env's plant always has the servo), consecutive after the rigid ones: the
# compiled step's loops rely on it.
EPS_DDOT, EPS_DOT, EPS = (len(RIGID_STATES) + ENGINE_STATES.index(name) for name in ENGINE_STATES)
SERVO_STATES = (EPS_DDOT, EPS_DOT, EPS)
N_SERVO_STATES = len(SERVO_STATES)
EPS_CMD_INPUT, ALPHA_TURB_INPUT = (INPUTS.index(name) for name in INPUTS)  # columns of B
THETA_MEAS_OUTPUT, Q_MEAS_OUTPUT = (SENSOR_OUTPUTS.index(name) for name in SENSOR_OUTPUTS)  # rows of C
N_SENSOR_OUTPUTS = len(SENSOR_OUTPUTS)


def first_modal_state(servo: bool) -> int:
    return len(RIGID_STATES) + (len(ENGINE_STATES) if servo else 0)


FIRST_MODAL_STATE = first_modal_state(servo=True)  # states 6, 7, ... are (eta_dot_i, eta_i) pairs


def state_names(servo: bool, mode_labels: Sequence[str]) -> tuple[str, ...]:
    """Names of the state vector: rigid, servo (if any), then eta_dot/eta per mode label."""
    names = [*RIGID_STATES, *(ENGINE_STATES if servo else ())]
    for label in mode_labels:
        names += [f"eta_dot_{label}", f"eta_{label}"]
    return tuple(names)


def eta_dot_states(servo: bool, n_modes: int) -> NDArray[np.int64]:
    """Indices of eta_dot_i, (n_modes,); eta_i follows each."""
    return first_modal_state(servo) + 2 * np.arange(n_modes, dtype=np.int64)


def eta_states(servo: bool, n_modes: int) -> NDArray[np.int64]:
    """Indices of eta_i, (n_modes,)."""
    return eta_dot_states(servo, n_modes) + 1


class Output(enum.IntEnum):
    """Columns of a batch step's output row (``core.StepResult.outputs``), units in the names:
    the physical signals (``info`` of the envs), then reward and the 0/1 episode-end flags."""

    TIME_S = 0
    THETA_RAD = 1
    THETA_CMD_RAD = 2
    ALPHA_RAD = 3
    Q_RAD_S = 4
    THETA_MEAS_RAD = 5
    Q_MEAS_RAD_S = 6
    EPS_RAD = 7
    EPS_DOT_RAD_S = 8
    EPS_DDOT_RAD_S2 = 9
    EPS_CMD_RAD = 10
    ALPHA_TURB_RAD = 11
    GUST_M_S = 12
    PEAK_DEFLECTION_M = 13
    LOAD_FRACTION = 14
    ENGINE_MOMENT_N_M = 15
    QBAR_ALPHA_PA_RAD = 16
    TIME_ON_DEFLECTION_LIMIT_S = 17
    TIME_ON_RATE_LIMIT_S = 18
    COST_DEFLECTION_LIMIT = 19
    COST_RATE_LIMIT = 20
    COST_LOAD = 21
    REWARD = 22
    TERMINATED = 23
    TRUNCATED = 24
    BROKE_UP = 25


class SensedObservation(enum.IntEnum):
    """Entries of the ``observation="sensed"`` observation (``task.sensed_observation``)."""

    THETA_ERROR_RAD = 0  # theta_cmd - theta_meas
    Q_MEAS_RAD_S = 1
    THETA_CMD_RAD = 2
    PREVIOUS_ACTION = 3


class FullObservationTail(enum.IntEnum):
    """Entries of the privileged ``observation="full"`` after the model's n_states states
    (entry n_states + k is member k): the two Dryden states, the command, the previous action."""

    GUST_STATE_1 = 0
    GUST_STATE_2 = 1
    THETA_CMD_RAD = 2
    PREVIOUS_ACTION = 3


SENSED_OBSERVATION_NAMES: tuple[str, ...] = tuple(entry.name.lower() for entry in SensedObservation)
FULL_OBSERVATION_TAIL_NAMES: tuple[str, ...] = tuple(entry.name.lower() for entry in FullObservationTail)
OUTPUT_NAMES: tuple[str, ...] = tuple(column.name.lower() for column in Output)
N_SIGNALS = int(Output.REWARD)  # the signals come first
SIGNAL_NAMES: tuple[str, ...] = OUTPUT_NAMES[:N_SIGNALS]
N_OUTPUTS = len(OUTPUT_NAMES)
assert [int(column) for column in Output] == list(range(N_OUTPUTS)), "Output columns must be 0, 1, 2, ..."
assert [int(entry) for entry in SensedObservation] == list(range(len(SensedObservation)))
assert [int(entry) for entry in FullObservationTail] == list(range(len(FullObservationTail)))

"""Packing of a batch's constants for the compiled step (``kernel.py``); no compiled code here.

The compiled functions take plain arrays only: numba types a call's arguments on every call,
and a tuple of arrays costs microseconds where an array costs tens of nanoseconds. So the
constants travel packed, under the index names below: ``shared`` (settings, Dryden matrices,
ziggurat tables, command schedule), ``member_params`` (each dispersion member's matrices, at
offsets given by ``layout``), and the per-env state (``BatchState``) and scratch
(``Workspace``). The compiled step reads these names as literals; its cache fingerprint
covers this file's source (``kernel.baked_constants``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from flexlaunch_env.model.layout import N_SENSOR_OUTPUTS, N_SERVO_STATES, SERVO_STATES, FloatArray
from flexlaunch_env.sim.config import RewardWeights
from flexlaunch_env.sim.noise import STATE_WORDS, ZIGGURAT, ZIGGURAT_LAYERS
from flexlaunch_env.sim.simulator import DiscreteLauncher, zoh

# shared (n_shared,): settings, then the reward's cost weights, the Dryden matrices, the
# ziggurat tables and the command schedule.
(
    ACTION_SCALE_RAD,
    MAX_DEFLECTION_RAD,
    MAX_RATE_RAD_S,
    DT_S,
    SUBSTEPS,
    VELOCITY_M_S,
    DIVERGENCE_RAD,
    SENSOR_ANGLE_NOISE_RAD,
    SENSOR_ANGLE_BIAS_RAD,
    MAX_STEPS,
    FULL_OBSERVATION,
    USE_SCHEDULE,
    N_DEFLECTION_STATIONS,
    TERMINATION_PENALTY,
    RANDOM_STEP,  # 1: a reset draws the step's amplitude and onset
    RANDOM_STEP_MAX_DEG,
    RANDOM_ONSET_MAX_S,
    PITCH_COMMAND_RAD,
    SENSOR_RATE_NOISE_RAD_S,
    SENSOR_RATE_BIAS_RAD_S,
    COST_WEIGHTS,  # (N_COST_WEIGHTS,) RewardWeights.cost_weights, task.step_cost's order
) = range(21)
N_COST_WEIGHTS = len(RewardWeights.cost_fields())
GUST_TRANSITION_T = COST_WEIGHTS + N_COST_WEIGHTS  # (2, 2) Dryden transition, transposed
GUST_NOISE_T = GUST_TRANSITION_T + 4  # (2, 2)
GUST_OUTPUT = GUST_NOISE_T + 4  # (2,) w (m/s) from the Dryden state
GUST_STATIONARY = GUST_OUTPUT + 2  # (2, 2) a factor of the stationary covariance (reset draws)
ZIGGURAT_K = GUST_STATIONARY + 4  # (256,) noise.ZIGGURAT's rows k, w, f
ZIGGURAT_W = ZIGGURAT_K + ZIGGURAT_LAYERS
ZIGGURAT_F = ZIGGURAT_W + ZIGGURAT_LAYERS
SCHEDULE = ZIGGURAT_F + ZIGGURAT_LAYERS  # (k, 2) rows (t_s, theta_cmd_rad) to the end

# member_params (n_members, n_params): one model's matrices, at offsets given by the layout
# (n_fields, 3) = (offset, rows, cols) per field. Matrices are transposed for axpy loops.
(
    SERVO_SUB_PHI_T,  # (3, 3) F^T
    SERVO_SUB_GAMMA,  # (1, 3) g
    SERVO_STEP_T,  # (4, 3) full-step servo transition and input (eps_cmd), transposed
    VEHICLE_STEP_T,  # (n_v + 5, n_v) full step from (vehicle, servo, u), transposed
    LIMITED_PHI_T,  # (n_v, n_v) (P^N)^T
    LIMITED_SERVO_T,  # (3 N, n_v) row 3 j + c: column c of P^(N-1-j) Q
    LIMITED_GAMMA_T,  # (2, n_v) (sum_j P^(N-1-j) R)^T
    SENSOR_T,  # (n_states, 2) C^T (Eqs. [53]-[54]), rows ordered vehicle states then servo
    LOADS,  # (n_eta, n_stations) eta -> deflection (m) at the peak nodes, then moment / yield moment at the peak midpoints
    MEMBER_SCALARS,  # (1, 2) qbar (Pa), engine swivel inertia I_e (kg m^2)
    SERVO_PREDICTION,  # (4, 2 N) (servo states, eps_cmd) -> (eps_dot, eps) at each sub-step end
    N_FIELDS,
) = range(12)

# floats (n_env, n_states + 7): x, then these columns after the states.
GUST_COLUMN, PREVIOUS_ACTION_COLUMN, LIMIT_TIME_COLUMN, ONSET_COLUMN, AMPLITUDE_COLUMN = 0, 2, 3, 5, 6
N_EXTRA_COLUMNS = 7
# ints (n_env, 3): PINNED_MEMBER is the plant's dispersion_member per env, -1 for a drawn one
STEP_COUNT, MEMBER, PINNED_MEMBER = 0, 1, 2
N_INT_COLUMNS = 3

ROWS_PER_CHUNK = 64  # envs per parallel work item (scratch arrays are per chunk)
CACHE_LINE_BYTES = 64
PARALLEL_FROM_ENVS = 256  # smaller batches run on one thread
MAX_THREADS: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # set_num_threads cannot exceed it


def member_fields(simulator: DiscreteLauncher, loads_matrix: FloatArray, engine_inertia_kg_m2: float) -> list[FloatArray]:
    """The split ZOH of one discretised model (its control step and sub-steps), by field."""
    model, substeps = simulator.model, simulator.substeps
    servo = list(SERVO_STATES)
    vehicle = vehicle_columns(model.n_states)
    if np.any(model.A[np.ix_(servo, vehicle)]) or np.any(model.B[servo, 1]) or np.any(model.B[vehicle, 0]):
        raise ValueError("the compiled step needs a servo driven by eps_cmd alone and not fed back by the vehicle (Eq. [39])")
    phi, gamma = simulator.phi, simulator.gamma
    sub_phi, sub_gamma = simulator.sub_phi_t.T, simulator.sub_gamma_t.T
    servo_phi, servo_gamma = zoh(model.A[np.ix_(servo, servo)], model.B[servo, :1], simulator.dt_s)
    servo_sub_phi, servo_sub_gamma = zoh(model.A[np.ix_(servo, servo)], model.B[servo, :1], simulator.sub_dt_s)
    P, Q, R = sub_phi[np.ix_(vehicle, vehicle)], sub_phi[np.ix_(vehicle, servo)], sub_gamma[vehicle]
    powers = [np.eye(len(vehicle))]  # P^0 ... P^N
    for _ in range(substeps):
        powers.append(P @ powers[-1])
    limited_servo = np.hstack([powers[substeps - 1 - j] @ Q for j in range(substeps)])  # (n_v, 3 N)
    limited_gamma = np.sum([powers[substeps - 1 - j] @ R for j in range(substeps)], axis=0)
    fields = {
        SERVO_SUB_PHI_T: servo_sub_phi.T,
        SERVO_SUB_GAMMA: servo_sub_gamma.T,
        # Inputs in scratch order (vehicle, servo, u: consecutive rows), so one product each.
        SERVO_STEP_T: np.vstack([servo_phi.T, servo_gamma.T]),
        VEHICLE_STEP_T: np.vstack([phi[np.ix_(vehicle, vehicle)].T, phi[np.ix_(vehicle, servo)].T, gamma[vehicle].T]),
        LIMITED_PHI_T: powers[substeps].T,
        LIMITED_SERVO_T: limited_servo.T,
        LIMITED_GAMMA_T: limited_gamma.T,
        SENSOR_T: model.C[:, vehicle + servo].T,  # rows in scratch order: vehicle states, then servo
        LOADS: loads_matrix,  # (n_eta, n_stations): the peak stations (plant.peak_station_columns)
        MEMBER_SCALARS: np.array([[model.vehicle.flight.dynamic_pressure_pa, engine_inertia_kg_m2]]),
        SERVO_PREDICTION: simulator.servo_prediction,  # the unstopped servo at the sub-step ends
    }
    return [np.atleast_2d(np.asarray(fields[index], dtype=float)) for index in range(N_FIELDS)]


def vehicle_columns(n_states: int) -> list[int]:
    """State indices of everything but the servo."""
    return [i for i in range(n_states) if i not in SERVO_STATES]


class KernelData(NamedTuple):
    """Everything constant in a batch's step, packed (see the index names above)."""

    member_params: FloatArray  # (n_members, n_params)
    layout: np.ndarray  # (N_FIELDS, 3) int64
    shared: FloatArray  # (n_shared,)

    @classmethod
    def pack(
        cls,
        members: list[list[FloatArray]],
        settings: dict[int, float],
        gust: tuple[FloatArray, ...],
        schedule: FloatArray,
    ) -> KernelData:
        shapes = [field.shape for field in members[0]]
        if any([field.shape for field in fields] != shapes for fields in members):
            raise ValueError("members of one batch must share their matrix shapes")
        sizes = [rows * cols for rows, cols in shapes]
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        layout = np.array([[offset, rows, cols] for offset, (rows, cols) in zip(offsets, shapes, strict=True)], dtype=np.int64)
        member_params = np.stack([np.concatenate([field.ravel() for field in fields]) for fields in members])
        head = np.zeros(GUST_TRANSITION_T)
        for index, value in settings.items():
            head[index] = value
        if len(settings) != GUST_TRANSITION_T:
            raise ValueError(f"expected {GUST_TRANSITION_T} settings, got {len(settings)}")
        shared = np.concatenate([head, *(np.ravel(part) for part in gust), ZIGGURAT.ravel(), np.ravel(schedule)])
        return cls(member_params, layout, shared)


def max_chunks(n_envs: int, n_members: int) -> int:
    return n_envs // ROWS_PER_CHUNK + n_members


N_INPUTS = 2  # u = (eps_cmd, alpha_turb)
N_LIMIT_TIMES = 2  # (time on the deflection limit, on the rate limit)
N_PEAKS = 2  # (peak deflection, peak load fraction)
N_DRAWS = 4  # a step's standard normals: two for the turbulence, then the angle's and the rate's noise
N_PENDING = 2  # _draw_normals' bookkeeping (layer, magnitude of a missed word)


def scratch_offsets(n_states: int, n_eta: int, n_stations: int, substeps: int) -> tuple[int, ...]:
    """First rows of the parts of a chunk's scratch block, one column per env (``kernel._advance_chunk``):

    vehicle states | servo states | inputs u | servo history (per sub-step) | new vehicle states |
    new servo states | measured (theta, q) | limit times | eta | stations | peaks | vehicle
    states after a limited step | servo prediction (eps_dot, eps per sub-step) | flag | normals |
    their bookkeeping; the last entry is the block's row count.

    The servo rows follow the vehicle rows and the inputs the servo rows, in the old and the new
    state alike, so one product covers (vehicle, servo, u). Plain arithmetic: the compiled step
    calls it too, so the layout is written here only."""
    n_v = n_states - N_SERVO_STATES
    vehicle = 0
    servo0 = vehicle + n_v
    inputs = servo0 + N_SERVO_STATES
    history = inputs + N_INPUTS
    new = history + N_SERVO_STATES * substeps
    servo = new + n_v
    measured = servo + N_SERVO_STATES
    limit_time = measured + N_SENSOR_OUTPUTS
    eta = limit_time + N_LIMIT_TIMES
    stations = eta + n_eta
    peaks = stations + n_stations
    limited = peaks + N_PEAKS
    prediction = limited + n_v
    flag = prediction + 2 * substeps
    draws = flag + 1
    pending = draws + N_DRAWS
    rows = pending + N_PENDING
    return (
        vehicle, servo0, inputs, history, new, servo, measured, limit_time, eta, stations, peaks, limited, prediction,
        flag, draws, pending, rows,
    )  # fmt: skip


def scratch_rows(n_states: int, n_eta: int, n_stations: int, substeps: int) -> int:
    """Rows of a chunk's scratch block (``scratch_offsets``)."""
    return scratch_offsets(n_states, n_eta, n_stations, substeps)[-1]


class BatchState(NamedTuple):
    """The mutable per-env arrays the kernel advances in place (the core's attributes view them)."""

    floats: FloatArray  # (n_env, n_states + N_EXTRA_COLUMNS): x, gust, previous action, limit times, onset, amplitude
    ints: np.ndarray  # (n_env, N_INT_COLUMNS) int64: step count (-1 before the first reset), member, pinned member
    streams: np.ndarray  # (n_env, 4) uint64 random stream per env (noise.py)


class Workspace(NamedTuple):
    """Scratch the kernel reuses from step to step (no allocation per step)."""

    order: np.ndarray  # (n_env,) int64 envs by member
    chunks: np.ndarray  # (max_chunks, 3) int64
    scratch: FloatArray  # (max threads, ROWS_PER_CHUNK * scratch_rows)
    words: np.ndarray  # (max threads, ROWS_PER_CHUNK, 4) uint64: copies of a chunk's random streams
    claimed: np.ndarray  # (max threads, 8) int64: column 0 is a worker's next chunk, a cache line each

    @classmethod
    def for_batch(cls, n_envs: int, n_members: int, n_states: int, n_eta: int, n_stations: int, substeps: int) -> Workspace:
        # One scratch row per thread numba may ever run (set_num_threads cannot exceed it).
        threads = MAX_THREADS if n_envs >= PARALLEL_FROM_ENVS else 1
        return cls(
            np.zeros(n_envs, dtype=np.int64),
            np.zeros((max_chunks(n_envs, n_members), 3), dtype=np.int64),
            cache_aligned_zeros((threads, ROWS_PER_CHUNK * scratch_rows(n_states, n_eta, n_stations, substeps))),
            cache_aligned_zeros((threads, ROWS_PER_CHUNK, STATE_WORDS), dtype=np.uint64),
            cache_aligned_zeros((threads, CACHE_LINE_BYTES // 8), dtype=np.int64),
        )


def cache_aligned_zeros(shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """Zeros whose first element starts a cache line (CACHE_LINE_BYTES). The scratch rows of
    a full chunk are then line-aligned too (ROWS_PER_CHUNK doubles is whole lines), so no
    vector load of a product straddles two lines: a scratch block 16 bytes off a line
    measured 14 % slower. A copy or a pickle of the array need not be aligned: ``LauncherCore``
    builds its workspace afresh on unpickling."""
    itemsize = np.dtype(dtype).itemsize
    if CACHE_LINE_BYTES % itemsize:
        raise ValueError(f"items of {itemsize} bytes cannot all start a {CACHE_LINE_BYTES}-byte line")
    size = math.prod(shape)
    buffer: np.ndarray = np.zeros(size + CACHE_LINE_BYTES // itemsize, dtype=dtype)
    start = (-buffer.ctypes.data % CACHE_LINE_BYTES) // itemsize
    return buffer[start : start + size].reshape(shape)

"""Compiled control step of a launcher batch: the fast path of ``LauncherCore`` (no gymnasium).

The same mathematics as the numpy reference (``simulator.DiscreteLauncher`` and
``LauncherCore.step_reference``), fused into one loop per env and compiled with numba, so
a step costs one call instead of about sixty numpy calls. Tests hold the two paths equal.

Servo/vehicle split. The servo does not feel the vehicle (A_ER = A_EF = 0, Eq. [39]), so in
the reference's N exact-ZOH sub-steps of a control step, with s the servo states
(eps_ddot, eps_dot, eps), v the other states and u = (eps_cmd, alpha_turb),

    s_{j+1} = stop(F s_j + g eps_cmd)          (servo alone; limits as hard stops)
    v_{j+1} = P v_j + Q s_j + R u              (vehicle rows of the sub-step ZOH)

and the vehicle at the end of the step is

    v_N = P^N v_0 + sum_j P^(N-1-j) Q s_j + (sum_j P^(N-1-j) R) u,

one (n_v, n_v) and one (n_v, 3 N) product instead of N full-state products. One more product
predicts the unstopped servo's (eps_dot, eps) at the N sub-step ends; an env it keeps clear
of the limits takes the full-step ZOH (exact), and only the others run the sub-steps.
Envs run in chunks of ROWS_PER_CHUNK of one dispersion member, one env per column of a
scratch block, so the products vectorise across envs; each sums its terms in one fixed
order (no re-association), so results do not depend on batch size or thread count. The
file also holds the compiled twins of noise.py's random streams and the compiled resets.
A chunk draws its envs' normals in one pass per draw (the ziggurat's fast path vectorises
across envs; the rare rest runs per env, out of line), and resets the envs the vector env
flags for autoreset instead of stepping them. The compiled code checks no index:
``LauncherCore`` validates shapes and rows first. What the compiled code reads is packed by
``packing.py`` (index names, ``KernelData``, ``BatchState``, ``Workspace``); this file holds
the compiled code, its dispatch (``bind_step``) and the guard against a stale cache.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

from flexlaunch_env.model.layout import (
    ALPHA,
    EPS,
    EPS_DDOT,
    EPS_DOT,
    FIRST_MODAL_STATE,
    N_SERVO_STATES,
    SERVO_STATES,
    THETA,
    FloatArray,
    FullObservationTail,
    Output,
    Q,
    SensedObservation,
)
from flexlaunch_env.sim import packing, task
from flexlaunch_env.sim.noise import INV_2_53, MAGNITUDE_MASK, STATE_WORDS, ZIGGURAT_INV_R, ZIGGURAT_LAYERS, ZIGGURAT_R
from flexlaunch_env.sim.packing import (
    ACTION_SCALE_RAD,
    AMPLITUDE_COLUMN,
    COST_WEIGHTS,
    DIVERGENCE_RAD,
    DT_S,
    FULL_OBSERVATION,
    GUST_COLUMN,
    GUST_NOISE_T,
    GUST_OUTPUT,
    GUST_STATIONARY,
    GUST_TRANSITION_T,
    LIMIT_TIME_COLUMN,
    LIMITED_GAMMA_T,
    LIMITED_PHI_T,
    LIMITED_SERVO_T,
    LOADS,
    MAX_DEFLECTION_RAD,
    MAX_RATE_RAD_S,
    MAX_STEPS,
    MAX_THREADS,
    MEMBER,
    MEMBER_SCALARS,
    N_COST_WEIGHTS,
    N_DEFLECTION_STATIONS,
    N_EXTRA_COLUMNS,
    ONSET_COLUMN,
    PARALLEL_FROM_ENVS,
    PINNED_MEMBER,
    PITCH_COMMAND_RAD,
    PREVIOUS_ACTION_COLUMN,
    RANDOM_ONSET_MAX_S,
    RANDOM_STEP,
    RANDOM_STEP_MAX_DEG,
    ROWS_PER_CHUNK,
    SCHEDULE,
    SENSOR_ANGLE_BIAS_RAD,
    SENSOR_ANGLE_NOISE_RAD,
    SENSOR_RATE_BIAS_RAD_S,
    SENSOR_RATE_NOISE_RAD_S,
    SENSOR_T,
    SERVO_PREDICTION,
    SERVO_STEP_T,
    SERVO_SUB_GAMMA,
    SERVO_SUB_PHI_T,
    STEP_COUNT,
    SUBSTEPS,
    TERMINATION_PENALTY,
    USE_SCHEDULE,
    VEHICLE_STEP_T,
    VELOCITY_M_S,
    ZIGGURAT_F,
    ZIGGURAT_K,
    ZIGGURAT_W,
    BatchState,
    KernelData,
    Workspace,
)

if SERVO_STATES != (EPS_DDOT, EPS_DDOT + 1, EPS_DDOT + 2):  # the scratch and write-back loops rely on it
    raise ImportError("kernel.py expects the servo states (eps_ddot, eps_dot, eps) consecutive in the state vector")
if N_SERVO_STATES != 3:  # _servo_substep and _limited_step carry the servo as three scalars
    raise ImportError("kernel.py is written for the 3rd-order servo of Eq. [15] (eps_ddot, eps_dot, eps)")
# The output row (n_env, len(Output)) is written by the names of layout.Output; a sensed
# observation has the entries of layout.SensedObservation, in task.sensed_observation's order.
N_SENSED = len(SensedObservation)


@overload(task.select)  # LLVM inlines it; numba-IR inlining of its branch trips a pedantic warning
def _select_branch(condition, if_true, if_false):
    """task.select per env: a branch (np.where on scalars would allocate a 0-d array)."""
    if isinstance(condition, numba.types.Boolean):

        def branch(condition, if_true, if_false):
            return if_true if condition else if_false

        return branch
    return None


# The task (task.py), inlined into the step: the same functions the numpy step calls on arrays.
_step_command = numba.njit(inline="always")(task.step_command_rad)
_scheduled_command = numba.njit(inline="always")(task.scheduled_command_rad)
_random_step = numba.njit(inline="always")(task.random_step)
_measured = numba.njit(inline="always")(task.measured)
_step_cost = numba.njit(inline="always")(task.step_cost)
_reward = numba.njit(inline="always")(task.reward)
_episode_end = numba.njit(inline="always")(task.episode_end)
_sensed_observation = numba.njit(inline="always")(task.sensed_observation)
# The scratch block's layout (packing.py), the same function that sizes the workspace.
_scratch_offsets = numba.njit(inline="always")(packing.scratch_offsets)

# a * b + c as one rounding (fma) in the step and the resets: 6 % faster. Every path (one env
# or a batch, a reset or an autoreset) fuses alike, so batches stay bit-identical to single
# envs; against the numpy reference the step differs by round-off, and on a CPU without fma
# numba compiles it unfused (other round-off). The ziggurat's slow path (_ziggurat_rest) is
# compiled with fastmath off, so the normals equal noise.py's bit for bit.
FUSED_MULTIPLY_ADD = {"contract"}


# Per-env random streams: xoshiro256++ and the ziggurat, as noise.py does in numpy.


@numba.njit(cache=True, inline="always")
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@numba.njit(cache=True, inline="always")
def next_uint64(state: np.ndarray, row: int) -> np.uint64:
    """xoshiro256++: the next 64-bit output of env ``row``'s stream, advancing it in place."""
    s0, s1, s2, s3 = state[row, 0], state[row, 1], state[row, 2], state[row, 3]
    result = _rotl(s0 + s3, 23) + s0
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[row, 0], state[row, 1], state[row, 2], state[row, 3] = s0, s1, s2, s3
    return result


@numba.njit(cache=True, inline="always")
def uniform(state: np.ndarray, row: int) -> float:
    """A uniform in [0, 1) (53 random bits) from env ``row``'s stream."""
    return float(next_uint64(state, row) >> np.uint64(11)) * INV_2_53


@numba.njit(cache=True, inline="always")
def _ziggurat_word(word: np.uint64, shared: FloatArray) -> tuple[float, int, int, bool]:
    """The ziggurat's fast path on one 64-bit word (noise.py): the low 8 bits pick the layer,
    the next the sign, 52 the magnitude. Returns (x, layer, magnitude, accepted), accepted when
    x lies inside the layer's rectangle (99 %). No branches, so a loop of it vectorises."""
    layer = np.int64(word & np.uint64(0xFF))  # signed: numba would unify an unsigned with int64 to float
    negative = ((word >> np.uint64(8)) & np.uint64(1)) == np.uint64(1)
    magnitude = np.int64((word >> np.uint64(9)) & MAGNITUDE_MASK)
    x = magnitude * shared[ZIGGURAT_W + layer]
    return (-x if negative else x), layer, magnitude, magnitude < shared[ZIGGURAT_K + layer]  # type: ignore[return-value]


@numba.njit(cache=True, fastmath=False)  # explicit: numba would pass a caller's fastmath on to it
def _ziggurat_rest(state: np.ndarray, row: int, shared: FloatArray, layer: int, magnitude: int, x: float) -> float:
    """``standard_normal`` after a word missed the fast path: the tail beyond r (Marsaglia
    1964) or the wedge test, then fresh words until one is accepted. Kept out of line: the
    rare path inlined would slow the common one several times over."""
    while True:
        if layer == 0:
            while True:
                xx = -ZIGGURAT_INV_R * math.log1p(-uniform(state, row))
                yy = -math.log1p(-uniform(state, row))
                if yy + yy > xx * xx:
                    return -(ZIGGURAT_R + xx) if (magnitude >> 8) & 1 == 1 else ZIGGURAT_R + xx
        f_below, f_layer = shared[ZIGGURAT_F + layer - 1], shared[ZIGGURAT_F + layer]
        if (f_below - f_layer) * uniform(state, row) + f_layer < math.exp(-0.5 * x * x):  # under the curve in the wedge
            return x
        x, layer, magnitude, accepted = _ziggurat_word(next_uint64(state, row), shared)
        if accepted:
            return x


@numba.njit(cache=True, inline="always")
def standard_normal(state: np.ndarray, row: int, shared: FloatArray) -> float:
    """A standard normal from env ``row``'s stream by the ziggurat (noise.py), its tables read
    from ``shared``."""
    x, layer, magnitude, accepted = _ziggurat_word(next_uint64(state, row), shared)
    return x if accepted else _ziggurat_rest(state, row, shared, layer, magnitude, x)


@numba.njit(cache=True, inline="always")
def _draw_normals(words: np.ndarray, shared: FloatArray, work: FloatArray, width: int, out_row: int, pending: int) -> None:
    """work[out_row, c] = ``standard_normal(words, c, shared)`` for every column, drawn as it
    draws them: the fast path for all columns in one loop (it vectorises across envs), then
    the rest column by column. Rows pending, pending + 1 hold a missed word's layer (-1 if
    accepted) and magnitude."""
    for c in range(width):
        x, layer, magnitude, accepted = _ziggurat_word(next_uint64(words, c), shared)
        work[out_row, c] = x
        work[pending, c] = -1.0 if accepted else float(layer)
        work[pending + 1, c] = float(magnitude)
    for c in range(width):
        if work[pending, c] >= 0.0:
            layer, magnitude = int(work[pending, c]), int(work[pending + 1, c])
            work[out_row, c] = _ziggurat_rest(words, c, shared, layer, magnitude, work[out_row, c])


@numba.njit(cache=True, inline="always")
def _servo_substep(
    params: FloatArray, m: int, layout: np.ndarray, state: tuple[float, float, float], eps_cmd: float, limits: tuple[float, float]
) -> tuple[float, float, float, bool, bool]:
    """One exact sub-step of the servo (eps_ddot, eps_dot, eps) (Eq. [15]), then the stroke and
    rate limits as stops, as ``simulator.clamp_servo``. Selects, not branches: limits come and go."""
    s0, s1, s2 = state
    f, g = layout[SERVO_SUB_PHI_T, 0], layout[SERVO_SUB_GAMMA, 0]  # F^T (3, 3) and g (1, 3)
    eps_ddot = params[m, g] * eps_cmd + params[m, f] * s0 + params[m, f + 3] * s1 + params[m, f + 6] * s2
    eps_dot = params[m, g + 1] * eps_cmd + params[m, f + 1] * s0 + params[m, f + 4] * s1 + params[m, f + 7] * s2
    eps = params[m, g + 2] * eps_cmd + params[m, f + 2] * s0 + params[m, f + 5] * s1 + params[m, f + 8] * s2
    max_deflection_rad, max_rate_rad_s = limits
    on_deflection = abs(eps) >= max_deflection_rad
    side = 1.0 if eps > 0.0 else -1.0
    eps = side * max_deflection_rad if on_deflection else eps
    eps_dot = 0.0 if on_deflection and eps_dot * side > 0.0 else eps_dot  # np.sign(eps_dot) == side
    eps_ddot = 0.0 if on_deflection and eps_ddot * side > 0.0 else eps_ddot
    on_rate = abs(eps_dot) >= max_rate_rad_s
    side = 1.0 if eps_dot > 0.0 else -1.0
    eps_dot = side * max_rate_rad_s if on_rate else eps_dot
    eps_ddot = 0.0 if on_rate and eps_ddot * side > 0.0 else eps_ddot
    return eps_ddot, eps_dot, eps, on_deflection, on_rate


@numba.njit(cache=True, inline="always")
def _command_rad(shared: FloatArray, floats: FloatArray, row: int, n_states: int, time_s: float) -> float:
    if shared[USE_SCHEDULE] > 0.0:
        return _scheduled_command(time_s, shared[SCHEDULE:])
    return _step_command(time_s, floats[row, n_states + ONSET_COLUMN], floats[row, n_states + AMPLITUDE_COLUMN])


@numba.njit(cache=True)
def _plan_chunks(member: np.ndarray, n_members: int, order: np.ndarray, chunks: np.ndarray) -> int:
    """Order envs by dispersion member into ``order`` and cut that order into chunks
    (member, start, stop) of at most ROWS_PER_CHUNK envs; returns the number of chunks."""
    n = member.shape[0]
    if n_members == 1:
        for row in range(n):
            order[row] = row
        n_chunks = 0
        for lo in range(0, n, ROWS_PER_CHUNK):
            chunks[n_chunks, 0], chunks[n_chunks, 1], chunks[n_chunks, 2] = 0, lo, min(lo + ROWS_PER_CHUNK, n)
            n_chunks += 1
        return n_chunks
    starts = np.zeros(n_members + 1, dtype=np.int64)
    for row in range(n):
        starts[member[row] + 1] += 1
    for m in range(n_members):
        starts[m + 1] += starts[m]
    filled = starts[:-1].copy()
    for row in range(n):
        order[filled[member[row]]] = row
        filled[member[row]] += 1
    n_chunks = 0
    for m in range(n_members):
        for lo in range(starts[m], starts[m + 1], ROWS_PER_CHUNK):
            chunks[n_chunks, 0], chunks[n_chunks, 1], chunks[n_chunks, 2] = m, lo, min(lo + ROWS_PER_CHUNK, starts[m + 1])
            n_chunks += 1
    return n_chunks


@numba.njit(cache=True, inline="always")
def _accumulate(
    params: FloatArray,
    m: int,
    layout: np.ndarray,
    field: int,
    work: FloatArray,
    flat: FloatArray,
    in_row: int,
    out_row: int,
    assign: bool = False,
) -> None:
    """work[out_row + i, c] (=, or +=) sum_k M[k, i] work[in_row + k, c] for the (n_in, n_out)
    field M of member m, one env per column; ``flat`` is ``work`` raveled. Plain indices, no
    array views: a view costs a reference count, which would dominate the step of one env.

    Every element adds its products in increasing k whichever loop is inner (assigning the
    k = 0 product gives what adding it to zero would), so a batch and a single env give
    bit-identical results.
    """
    offset, n_in, n_out = layout[field, 0], layout[field, 1], layout[field, 2]
    width = work.shape[1]
    k0 = 0
    if assign:
        for i in range(n_out):
            weight = params[m, offset + i] if n_in > 0 else 0.0
            for c in range(width):
                work[out_row + i, c] = weight * work[in_row, c] if n_in > 0 else 0.0
        k0 = 1
    if width == 1:  # one env: the rows are consecutive elements of flat, vectorise over outputs
        for k in range(k0, n_in):
            value = flat[in_row + k]
            base = offset + k * n_out
            for i in range(n_out):
                flat[out_row + i] += params[m, base + i] * value
        return
    if width < 8:
        for c in range(width):
            for k in range(k0, n_in):
                value = work[in_row + k, c]
                base = offset + k * n_out
                for i in range(n_out):
                    work[out_row + i, c] += params[m, base + i] * value
        return
    # Vectorise over envs, four inputs per pass over the outputs (fewer loads and stores).
    k = k0
    while k + 4 <= n_in:
        for i in range(n_out):
            w0 = params[m, offset + k * n_out + i]
            w1 = params[m, offset + (k + 1) * n_out + i]
            w2 = params[m, offset + (k + 2) * n_out + i]
            w3 = params[m, offset + (k + 3) * n_out + i]
            o, r = out_row + i, in_row + k
            for c in range(width):
                work[o, c] = (((work[o, c] + w0 * work[r, c]) + w1 * work[r + 1, c]) + w2 * work[r + 2, c]) + w3 * work[r + 3, c]
        k += 4
    while k < n_in:
        for i in range(n_out):
            weight = params[m, offset + k * n_out + i]
            for c in range(width):
                work[out_row + i, c] += weight * work[in_row + k, c]
        k += 1


@numba.njit(cache=True, inline="always")
def _update_peak(work: FloatArray, peak_row: int, value_row: int) -> None:
    """work[peak_row] = max(work[peak_row], |work[value_row]|) per env; NaN wins, as in np.max."""
    for c in range(work.shape[1]):
        value = abs(work[value_row, c])
        work[peak_row, c] = value if value > work[peak_row, c] or value != value else work[peak_row, c]


@numba.njit(cache=True, inline="always")
def _limited_step(
    member_params: FloatArray,
    m: int,
    layout: np.ndarray,
    shared: FloatArray,
    work: FloatArray,
    flat: FloatArray,
    width: int,
    n_v: int,
    servo0: int,
    inputs: int,
    history: int,
    servo: int,
    limit_time: int,
    limited: int,
    flag: int,
) -> None:
    """For the flagged envs of a chunk: the servo's N sub-steps (Eq. [15]) with the limits as
    stops, and the vehicle driven by that trajectory (the composed sub-step ZOH)."""
    n_sub = int(shared[SUBSTEPS])
    limits = (shared[MAX_DEFLECTION_RAD], shared[MAX_RATE_RAD_S])
    sub_dt_s = shared[DT_S] / n_sub
    for c in range(width):
        if work[flag, c] == 0.0:
            continue
        s0, s1, s2 = work[servo0, c], work[servo0 + 1, c], work[servo0 + 2, c]
        for j in range(n_sub):
            h = history + N_SERVO_STATES * j
            work[h, c], work[h + 1, c], work[h + 2, c] = s0, s1, s2
            s0, s1, s2, on_deflection, on_rate = _servo_substep(member_params, m, layout, (s0, s1, s2), work[inputs, c], limits)
            work[limit_time, c] += sub_dt_s if on_deflection else 0.0
            work[limit_time + 1, c] += sub_dt_s if on_rate else 0.0
        work[servo, c], work[servo + 1, c], work[servo + 2, c] = s0, s1, s2
    _accumulate(member_params, m, layout, LIMITED_PHI_T, work, flat, 0, limited, True)
    _accumulate(member_params, m, layout, LIMITED_SERVO_T, work, flat, history, limited)
    _accumulate(member_params, m, layout, LIMITED_GAMMA_T, work, flat, inputs, limited)


@numba.njit(cache=True, inline="always")
def _write_observation(
    shared: FloatArray,
    floats: FloatArray,
    row: int,
    command: float,
    theta_meas: float,
    q_meas: float,
    previous_action: float,
    observation: np.ndarray,
) -> None:
    """Env ``row``'s observation, as ``LauncherCore.observation``: the sensed entries
    (``task.sensed_observation``), or the full one (states, then ``layout.FullObservationTail``)."""
    if shared[FULL_OBSERVATION] > 0.0:
        n_states = floats.shape[1] - N_EXTRA_COLUMNS
        for k in range(n_states):
            observation[row, k] = floats[row, k]
        tail = observation[row, n_states:]
        tail[FullObservationTail.GUST_STATE_1] = floats[row, n_states + GUST_COLUMN]
        tail[FullObservationTail.GUST_STATE_2] = floats[row, n_states + GUST_COLUMN + 1]
        tail[FullObservationTail.THETA_CMD_RAD] = command
        tail[FullObservationTail.PREVIOUS_ACTION] = previous_action
    else:
        sensed = _sensed_observation(command, theta_meas, q_meas, previous_action)
        for k in range(N_SENSED):
            observation[row, k] = sensed[k]


@numba.njit(cache=True, fastmath=FUSED_MULTIPLY_ADD)
def _advance_chunk(
    member_params: FloatArray,
    layout: np.ndarray,
    shared: FloatArray,
    floats: FloatArray,
    ints: np.ndarray,
    streams: np.ndarray,
    actions: FloatArray,
    resetting: np.ndarray,
    order: np.ndarray,
    lo: int,
    hi: int,
    m: int,
    scratch: FloatArray,
    words: np.ndarray,
    observation: np.ndarray,
    out: FloatArray,
    rewards: FloatArray,
    terminations: np.ndarray,
    truncations: np.ndarray,
) -> None:
    """Advance the envs order[lo:hi] (all of dispersion member m) one control step, one env
    per column of a scratch block; the envs flagged in ``resetting`` are reset instead (their
    columns are computed and dropped)."""
    width = hi - lo
    n_sub = int(shared[SUBSTEPS])
    n_states = floats.shape[1] - N_EXTRA_COLUMNS
    n_v = n_states - N_SERVO_STATES
    n_eta, n_stations = layout[LOADS, 1], layout[LOADS, 2]
    n_defl = int(shared[N_DEFLECTION_STATIONS])
    (
        vehicle, servo0, inputs, history, new, servo, measured, limit_time, eta, stations, peaks, limited, prediction,
        flag, draws, pending, n_rows,
    ) = _scratch_offsets(n_states, n_eta, n_stations, n_sub)  # fmt: skip
    flat = scratch[: n_rows * width]
    work = flat.reshape((n_rows, width))

    # Gather states and inputs u = (eps_cmd, alpha_turb); zero the accumulators.
    g_col = n_states + GUST_COLUMN
    for c in range(width):
        row = order[lo + c]
        for i in range(n_v):
            work[vehicle + i, c] = floats[row, i if i < EPS_DDOT else i + N_SERVO_STATES]
        for i in range(N_SERVO_STATES):
            work[servo0 + i, c] = floats[row, SERVO_STATES[i]]
        work[inputs, c] = min(max(actions[row], -1.0), 1.0) * shared[ACTION_SCALE_RAD]  # actions are clipped
        gust_m_s = floats[row, g_col] * shared[GUST_OUTPUT] + floats[row, g_col + 1] * shared[GUST_OUTPUT + 1]
        work[inputs + 1, c] = gust_m_s / shared[VELOCITY_M_S]  # Section VI: Delta alpha_t = Delta w / u0
    for i in range(limit_time * width, (limit_time + 2) * width):  # the other accumulators start by assigning
        flat[i] = 0.0
    for i in range(peaks * width, (peaks + 2) * width):
        flat[i] = 0.0

    # The full-step ZOH (exact while the servo stays inside its limits), and the servo's own
    # (eps_dot, eps) at every sub-step end to tell whether it does.
    _accumulate(member_params, m, layout, VEHICLE_STEP_T, work, flat, vehicle, new, True)  # rows vehicle .. inputs + 1
    _accumulate(member_params, m, layout, SERVO_STEP_T, work, flat, servo0, servo, True)  # rows servo0 .. inputs
    _accumulate(member_params, m, layout, SERVO_PREDICTION, work, flat, servo0, prediction, True)
    max_deflection_rad, max_rate_rad_s = shared[MAX_DEFLECTION_RAD], shared[MAX_RATE_RAD_S]
    # flag: the largest |eps_dot| / limit or |eps| / limit, now or at a sub-step end, then 0/1
    inverse_rate, inverse_deflection = 1.0 / max_rate_rad_s, 1.0 / max_deflection_rad
    for c in range(width):
        rate, deflection = abs(work[servo0 + 1, c]) * inverse_rate, abs(work[servo0 + 2, c]) * inverse_deflection
        work[flag, c] = rate if rate > deflection else deflection
    for j in range(n_sub):
        for c in range(width):
            rate = abs(work[prediction + 2 * j, c]) * inverse_rate
            deflection = abs(work[prediction + 2 * j + 1, c]) * inverse_deflection
            largest = rate if rate > deflection else deflection
            work[flag, c] = largest if largest > work[flag, c] else work[flag, c]
    margin = 1.0 - 1e-9  # round-off between the prediction and the sub-steps: err towards sub-stepping
    any_limited = False
    for c in range(width):
        near = work[flag, c] >= margin
        work[flag, c] = 1.0 if near else 0.0
        any_limited = any_limited or near
    if any_limited:
        _limited_step(
            member_params, m, layout, shared, work, flat, width, n_v, servo0, inputs, history, servo, limit_time, limited, flag
        )
        for c in range(width):
            if work[flag, c] > 0.0:
                for i in range(n_v):
                    work[new + i, c] = work[limited + i, c]

    # Sensors (Eqs. [53]-[54]) and loads (Eq. [13]; M = EI dpsi/dx over the yield moment).
    _accumulate(member_params, m, layout, SENSOR_T, work, flat, new, measured, True)
    for e in range(n_eta):
        for c in range(width):
            work[eta + e, c] = work[new + FIRST_MODAL_STATE - N_SERVO_STATES + 1 + 2 * e, c]
    _accumulate(member_params, m, layout, LOADS, work, flat, eta, stations, True)
    for k in range(n_stations):
        _update_peak(work, peaks if k < n_defl else peaks + 1, stations + k)

    # Per env: turbulence, clock, reward, episode end, observation, outputs.
    weights = shared[COST_WEIGHTS : COST_WEIGHTS + N_COST_WEIGHTS]  # RewardWeights.cost_weights
    scalars = layout[MEMBER_SCALARS, 0]
    qbar_pa, engine_inertia_kg_m2 = member_params[m, scalars], member_params[m, scalars + 1]
    # The step's normals from copies of the chunk's streams (written back below, except for
    # the resetting envs, whose resets draw from the streams as they were).
    for c in range(width):
        for k in range(STATE_WORDS):
            words[c, k] = streams[order[lo + c], k]
    _draw_normals(words, shared, work, width, draws, pending)
    _draw_normals(words, shared, work, width, draws + 1, pending)
    noisy = shared[SENSOR_ANGLE_NOISE_RAD] > 0.0 or shared[SENSOR_RATE_NOISE_RAD_S] > 0.0
    if noisy:  # the angle's, then the rate's (config.PlantConfig.sensor_noisy)
        _draw_normals(words, shared, work, width, draws + 2, pending)
        _draw_normals(words, shared, work, width, draws + 3, pending)
    n_members = member_params.shape[0]
    for c in range(width):
        row = order[lo + c]
        if resetting[row]:  # autoreset: the new episode's first observation, reward 0, no flags
            _reset_row(shared, floats, ints, streams, n_members, row)
            _write_reset_row(member_params, layout, shared, floats, ints, row, observation, out)
            rewards[row], terminations[row], truncations[row] = 0.0, False, False
            continue
        for k in range(EPS_DDOT):  # scratch order (vehicle, then servo) back to state order
            floats[row, k] = work[new + k, c]
        for k in range(N_SERVO_STATES):
            floats[row, EPS_DDOT + k] = work[servo + k, c]
        for k in range(EPS + 1, n_states):
            floats[row, k] = work[new + k - N_SERVO_STATES, c]
        for k in range(STATE_WORDS):
            streams[row, k] = words[c, k]
        gust_draw_0, gust_draw_1 = work[draws, c], work[draws + 1, c]
        angle_draw = work[draws + 2, c] if noisy else 0.0
        rate_draw = work[draws + 3, c] if noisy else 0.0
        gust_0, gust_1 = floats[row, g_col], floats[row, g_col + 1]
        t, q = GUST_TRANSITION_T, GUST_NOISE_T  # Dryden: one exact step driven by the env's stream
        floats[row, g_col] = gust_0 * shared[t] + gust_1 * shared[t + 2] + gust_draw_0 * shared[q] + gust_draw_1 * shared[q + 2]
        floats[row, g_col + 1] = (
            gust_0 * shared[t + 1] + gust_1 * shared[t + 3] + gust_draw_0 * shared[q + 1] + gust_draw_1 * shared[q + 3]
        )
        gust_m_s = floats[row, g_col] * shared[GUST_OUTPUT] + floats[row, g_col + 1] * shared[GUST_OUTPUT + 1]
        alpha_turb_next = gust_m_s / shared[VELOCITY_M_S]

        ints[row, STEP_COUNT] += 1
        floats[row, n_states + LIMIT_TIME_COLUMN] += work[limit_time, c]
        floats[row, n_states + LIMIT_TIME_COLUMN + 1] += work[limit_time + 1, c]
        time_s = ints[row, STEP_COUNT] * shared[DT_S]
        command = _command_rad(shared, floats, row, n_states, time_s)
        alpha, theta, q_rad_s = floats[row, ALPHA], floats[row, THETA], floats[row, Q]
        eps_ddot, eps_dot, eps = floats[row, EPS_DDOT], floats[row, EPS_DOT], floats[row, EPS]
        engine_moment_n_m = engine_inertia_kg_m2 * eps_ddot  # M_e = I_e eps_ddot
        qbar_alpha = qbar_pa * (alpha + alpha_turb_next)
        load_fraction = work[peaks + 1, c]

        # Reward r = exp(-c) (RewardWeights) and episode end.
        action = min(max(actions[row], -1.0), 1.0)
        error = command - theta
        previous_action = floats[row, n_states + PREVIOUS_ACTION_COLUMN]
        cost = _step_cost(error, action, previous_action, load_fraction, engine_moment_n_m, weights)
        nan_if_not_finite = 0.0
        for k in range(n_states):
            nan_if_not_finite += floats[row, k] * 0.0  # inf * 0 and NaN * 0 are NaN
        finite = nan_if_not_finite == 0.0
        terminated, truncated, broke_up = _episode_end(
            finite, error, shared[DIVERGENCE_RAD], load_fraction, ints[row, STEP_COUNT], shared[MAX_STEPS]
        )
        reward = _reward(cost, terminated, shared[TERMINATION_PENALTY])
        floats[row, n_states + PREVIOUS_ACTION_COLUMN] = action

        theta_meas = _measured(work[measured, c], shared[SENSOR_ANGLE_BIAS_RAD], shared[SENSOR_ANGLE_NOISE_RAD], angle_draw)
        q_meas = _measured(work[measured + 1, c], shared[SENSOR_RATE_BIAS_RAD_S], shared[SENSOR_RATE_NOISE_RAD_S], rate_draw)
        _write_observation(shared, floats, row, command, theta_meas, q_meas, action, observation)

        deflection_time, rate_time = work[limit_time, c], work[limit_time + 1, c]
        # The output row, in OUTPUT_NAMES order (one store each: a tuple indexed in a loop would branch).
        out[row, Output.TIME_S] = time_s
        out[row, Output.THETA_RAD] = theta
        out[row, Output.THETA_CMD_RAD] = command
        out[row, Output.ALPHA_RAD] = alpha
        out[row, Output.Q_RAD_S] = q_rad_s
        out[row, Output.THETA_MEAS_RAD] = theta_meas
        out[row, Output.Q_MEAS_RAD_S] = q_meas
        out[row, Output.EPS_RAD] = eps
        out[row, Output.EPS_DOT_RAD_S] = eps_dot
        out[row, Output.EPS_DDOT_RAD_S2] = eps_ddot
        out[row, Output.EPS_CMD_RAD] = work[inputs, c]
        out[row, Output.ALPHA_TURB_RAD] = work[inputs + 1, c]
        out[row, Output.GUST_M_S] = gust_m_s
        out[row, Output.PEAK_DEFLECTION_M] = work[peaks, c]
        out[row, Output.LOAD_FRACTION] = load_fraction
        out[row, Output.ENGINE_MOMENT_N_M] = engine_moment_n_m
        out[row, Output.QBAR_ALPHA_PA_RAD] = qbar_alpha
        out[row, Output.TIME_ON_DEFLECTION_LIMIT_S] = deflection_time
        out[row, Output.TIME_ON_RATE_LIMIT_S] = rate_time
        out[row, Output.COST_DEFLECTION_LIMIT] = 1.0 if deflection_time > 0.0 else 0.0
        out[row, Output.COST_RATE_LIMIT] = 1.0 if rate_time > 0.0 else 0.0
        out[row, Output.COST_LOAD] = load_fraction
        out[row, Output.REWARD] = reward
        out[row, Output.TERMINATED] = 1.0 if terminated else 0.0
        out[row, Output.TRUNCATED] = 1.0 if truncated else 0.0
        out[row, Output.BROKE_UP] = 1.0 if broke_up else 0.0
        rewards[row], terminations[row], truncations[row] = reward, terminated, truncated


@numba.njit(cache=True)
def _step_serial(
    member_params: FloatArray,
    layout: np.ndarray,
    shared: FloatArray,
    floats: FloatArray,
    ints: np.ndarray,
    streams: np.ndarray,
    order: np.ndarray,
    chunks: np.ndarray,
    scratch: FloatArray,
    words: np.ndarray,
    actions: FloatArray,
    resetting: np.ndarray,
    observation: np.ndarray,
    out: FloatArray,
    rewards: FloatArray,
    terminations: np.ndarray,
    truncations: np.ndarray,
) -> None:
    n_chunks = _plan_chunks(ints[:, MEMBER], member_params.shape[0], order, chunks)
    for index in range(n_chunks):
        m, lo, hi = chunks[index, 0], chunks[index, 1], chunks[index, 2]
        _advance_chunk(
            member_params, layout, shared, floats, ints, streams, actions, resetting, order, lo, hi, m, scratch[0],
            words[0], observation, out, rewards, terminations, truncations,
        )  # fmt: skip


@intrinsic
def _claim_next(typingctx, counters, worker):
    """``counters[worker, 0]``, incremented atomically (LLVM atomicrmw add): the parallel step's
    threads claim chunks from a worker's range with it."""
    if not (isinstance(counters, types.Array) and counters.dtype == types.int64 and counters.ndim == 2):
        return None

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        row = context.cast(builder, args[1], signature.args[1], types.intp)
        indices = [row, context.get_constant(types.intp, 0)]
        pointer = cgutils.get_item_pointer(context, builder, signature.args[0], array, indices)
        return builder.atomic_rmw("add", pointer, context.get_constant(types.int64, 1), "monotonic")

    return types.int64(counters, worker), codegen


@numba.njit(cache=True, parallel=True)
def _step_parallel(
    member_params: FloatArray,
    layout: np.ndarray,
    shared: FloatArray,
    floats: FloatArray,
    ints: np.ndarray,
    streams: np.ndarray,
    order: np.ndarray,
    chunks: np.ndarray,
    scratch: FloatArray,
    words: np.ndarray,
    claimed: np.ndarray,
    actions: FloatArray,
    resetting: np.ndarray,
    observation: np.ndarray,
    out: FloatArray,
    rewards: FloatArray,
    terminations: np.ndarray,
    truncations: np.ndarray,
    workers: int,
) -> None:
    """The chunks on ``workers`` threads (numba's thread count for the call). Each worker owns a
    contiguous range of chunks, as a static split would give it, and claims them one by one;
    a worker done with its range claims the rest of the others' (``claimed[w, 0]`` is worker
    w's next chunk). A thread slowed by another process so runs fewer chunks instead of holding
    the step up with an equal share; on a quiet machine each runs its own range, contiguous in
    memory. A chunk's result does not depend on the thread that runs it."""
    n_chunks = _plan_chunks(ints[:, MEMBER], member_params.shape[0], order, chunks)
    for w in range(workers):
        claimed[w, 0] = (n_chunks * w) // workers
    for worker in numba.prange(workers):  # one iteration per thread
        thread = numba.get_thread_id()
        for k in range(workers):
            victim = (worker + k) % workers
            end = (n_chunks * (victim + 1)) // workers
            while True:
                index: int = _claim_next(claimed, victim)  # type: ignore[call-arg]
                if index >= end:
                    break
                m, lo, hi = chunks[index, 0], chunks[index, 1], chunks[index, 2]
                _advance_chunk(
                    member_params, layout, shared, floats, ints, streams, actions, resetting, order, lo, hi, m,
                    scratch[thread], words[thread], observation, out, rewards, terminations, truncations,
                )  # fmt: skip


def bind_step(data: KernelData, state: BatchState, work: Workspace) -> tuple[Callable[..., None], Callable[..., None] | None]:
    """The step of one batch as ``step(actions, resetting, observation, out, rewards,
    terminations, truncations)``, its fixed arrays bound once (each call then passes seven
    arrays to the compiled function): the one-thread step, and the parallel one for a batch of
    at least PARALLEL_FROM_ENVS envs (else None). Both give the same results.

    Read: ``actions`` (n_env,) float64 normalised swivel commands; ``resetting`` (n_env,) bool,
    the envs to reset instead of step (the vector env's autoreset). Written: ``observation``
    (n_env, n_obs) float32, ``out`` (n_env, len(Output)) (layout.Output), and the reward and
    episode-end flags again as contiguous (n_env,) float64 and bool arrays.
    """
    n_envs = state.floats.shape[0]
    serial = functools.partial(_step_serial, *data, *state, work.order, work.chunks, work.scratch, work.words)
    if n_envs < PARALLEL_FROM_ENVS:
        return serial, None
    if work.scratch.shape[0] < MAX_THREADS:  # one scratch row per thread, or threads would share it
        raise RuntimeError(f"numba may run {MAX_THREADS} threads; the workspace has {work.scratch.shape[0]}")
    return serial, functools.partial(_step_parallel, *data, *state, *work)  # called with the thread count last


@numba.njit(cache=True, inline="always")
def _reset_row(shared: FloatArray, floats: FloatArray, ints: np.ndarray, streams: np.ndarray, n_members: int, row: int) -> None:
    """Reset env ``row`` from its stream, in the order of ``LauncherCore.reset_rows``'s numpy
    version: dispersion member, step amplitude and onset, stationary Dryden state."""
    n_states = floats.shape[1] - N_EXTRA_COLUMNS
    drawn = int(uniform(streams, row) * n_members) if n_members > 1 else 0  # drawn even when pinned
    ints[row, MEMBER] = drawn if ints[row, PINNED_MEMBER] < 0 else ints[row, PINNED_MEMBER]
    ints[row, STEP_COUNT] = 0
    for k in range(floats.shape[1]):
        floats[row, k] = 0.0
    if shared[RANDOM_STEP] > 0.0:
        amplitude_draw = uniform(streams, row)
        onset_draw = uniform(streams, row)
        amplitude, onset = _random_step(amplitude_draw, onset_draw, shared[RANDOM_STEP_MAX_DEG], shared[RANDOM_ONSET_MAX_S])
        floats[row, n_states + AMPLITUDE_COLUMN] = amplitude
        floats[row, n_states + ONSET_COLUMN] = onset
    else:
        floats[row, n_states + AMPLITUDE_COLUMN] = shared[PITCH_COMMAND_RAD]
    z0 = standard_normal(streams, row, shared)
    z1 = standard_normal(streams, row, shared)
    f = GUST_STATIONARY
    floats[row, n_states + GUST_COLUMN] = z0 * shared[f] + z1 * shared[f + 1]
    floats[row, n_states + GUST_COLUMN + 1] = z0 * shared[f + 2] + z1 * shared[f + 3]


@numba.njit(cache=True, inline="always")
def _write_reset_row(
    member_params: FloatArray,
    layout: np.ndarray,
    shared: FloatArray,
    floats: FloatArray,
    ints: np.ndarray,
    row: int,
    observation: np.ndarray,
    out: FloatArray,
) -> None:
    """Observation and output row of just-reset env ``row``, as ``initial_observation`` and
    ``initial_signals`` give them: zero states, bias-only measurements, reward 0, no flags."""
    n_states = floats.shape[1] - N_EXTRA_COLUMNS
    g_col = n_states + GUST_COLUMN
    command = _command_rad(shared, floats, row, n_states, 0.0)
    angle_bias = _measured(0.0, shared[SENSOR_ANGLE_BIAS_RAD], shared[SENSOR_ANGLE_NOISE_RAD], 0.0)  # reset: bias only
    rate_bias = _measured(0.0, shared[SENSOR_RATE_BIAS_RAD_S], shared[SENSOR_RATE_NOISE_RAD_S], 0.0)
    gust_m_s = floats[row, g_col] * shared[GUST_OUTPUT] + floats[row, g_col + 1] * shared[GUST_OUTPUT + 1]
    alpha_turb = gust_m_s / shared[VELOCITY_M_S]
    for i in range(out.shape[1]):
        out[row, i] = 0.0
    out[row, Output.THETA_CMD_RAD] = command
    out[row, Output.THETA_MEAS_RAD] = angle_bias
    out[row, Output.Q_MEAS_RAD_S] = rate_bias
    out[row, Output.ALPHA_TURB_RAD] = alpha_turb
    out[row, Output.GUST_M_S] = gust_m_s
    out[row, Output.QBAR_ALPHA_PA_RAD] = member_params[ints[row, MEMBER], layout[MEMBER_SCALARS, 0]] * alpha_turb
    _write_observation(shared, floats, row, command, angle_bias, rate_bias, 0.0, observation)  # the reset states are zero


@numba.njit(cache=True, fastmath=FUSED_MULTIPLY_ADD)
def reset_envs(
    shared: FloatArray, floats: FloatArray, ints: np.ndarray, streams: np.ndarray, n_members: int, rows: np.ndarray
) -> None:
    """Reset the envs ``rows`` from their streams (``_reset_row``)."""
    for row in rows:
        _reset_row(shared, floats, ints, streams, n_members, row)


@numba.njit(cache=True, fastmath=FUSED_MULTIPLY_ADD)
def write_reset_outputs(
    member_params: FloatArray,
    layout: np.ndarray,
    shared: FloatArray,
    floats: FloatArray,
    ints: np.ndarray,
    rows: np.ndarray,
    observation: np.ndarray,
    out: FloatArray,
) -> None:
    """Observations and output rows of the just-reset envs ``rows`` (``_write_reset_row``)."""
    for row in rows:
        _write_reset_row(member_params, layout, shared, floats, ints, row, observation, out)


# --------------------------------------------------------------------------------------
# Stale-cache guard. numba's cache (cache=True) is keyed on this file alone, but the compiled
# code bakes in constants imported from noise.py, layout.py and packing.py and inlines task.py's functions:
# change one there and a cached kernel would run with the old value. Their fingerprint sits beside the cache; on a
# mismatch this module's cache files are removed before any compiled function loads them.

CACHE_FINGERPRINT_FILE = "kernel.baked-constants"


def baked_constants() -> dict[str, object]:
    """What the compiled code takes from other modules at compile time: constants it reads as
    literals, and the task functions it inlines (by their source). A test walks the compiled
    functions and checks that every name they read from another module is listed here."""
    return {
        "noise.INV_2_53": INV_2_53,
        "noise.MAGNITUDE_MASK": MAGNITUDE_MASK,
        "noise.STATE_WORDS": STATE_WORDS,
        "noise.ZIGGURAT_INV_R": ZIGGURAT_INV_R,
        "noise.ZIGGURAT_LAYERS": ZIGGURAT_LAYERS,
        "noise.ZIGGURAT_R": ZIGGURAT_R,
        "layout.ALPHA": ALPHA,
        "layout.THETA": THETA,
        "layout.Q": Q,
        "layout.EPS_DDOT": EPS_DDOT,
        "layout.EPS_DOT": EPS_DOT,
        "layout.EPS": EPS,
        "layout.SERVO_STATES": SERVO_STATES,
        "layout.N_SERVO_STATES": N_SERVO_STATES,
        "layout.FIRST_MODAL_STATE": FIRST_MODAL_STATE,
        "layout.Output": tuple((column.name, int(column)) for column in Output),
        "layout.SensedObservation": tuple((entry.name, int(entry)) for entry in SensedObservation),  # N_SENSED
        "layout.FullObservationTail": tuple((entry.name, int(entry)) for entry in FullObservationTail),
        "task.py": hashlib.sha256(inspect.getsource(task).encode()).hexdigest(),
        "packing.scratch_offsets": hashlib.sha256(inspect.getsource(packing.scratch_offsets).encode()).hexdigest(),
        "packing.py": tuple(  # every index name, by value (some derive from noise.py's tables and layout.py)
            (name, value) for name, value in sorted(vars(packing).items()) if name.isupper() and isinstance(value, int)
        ),
    }


def constants_fingerprint(constants: dict[str, object]) -> str:
    return hashlib.sha256(repr(sorted((name, repr(value)) for name, value in constants.items())).encode()).hexdigest()


def drop_stale_cache(directory: Path, fingerprint: str) -> list[Path]:
    """Remove this module's numba cache files in ``directory`` unless they were compiled with the
    constants of ``fingerprint``; record it. Returns the files removed."""
    marker = directory / CACHE_FINGERPRINT_FILE
    if marker.is_file() and marker.read_text() == fingerprint:
        return []
    stale = [path for pattern in ("kernel.*.nbi", "kernel.*.nbc") for path in directory.glob(pattern)]
    try:
        for path in stale:
            path.unlink(missing_ok=True)
        directory.mkdir(parents=True, exist_ok=True)
        marker.write_text(fingerprint)
    except OSError:  # a read-only install: numba caches elsewhere or not at all
        pass
    return stale


def _guard_cache() -> None:
    fingerprint = constants_fingerprint(baked_constants())
    dispatchers = [value for value in globals().values() if isinstance(value, numba.core.registry.CPUDispatcher)]
    for directory in {value.stats.cache_path for value in dispatchers}:
        if directory is not None:  # None: caching off for this function
            drop_stale_cache(Path(directory), fingerprint)


_guard_cache()

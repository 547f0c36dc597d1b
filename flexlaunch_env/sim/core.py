"""Batched episode logic shared by the single and the vector environment (no gymnasium).

One :class:`LauncherCore` holds n_env launchers of one configuration: their states, their
turbulence processes, their pitch commands, their clocks. The single env is this with
n_env = 1, so a vector env and N single envs seeded alike step identically.

Random numbers: each env owns a xoshiro256++ stream (``noise.py``), seeded by a seeded reset
(from ``numpy.random.default_rng(seed)``) and continued by an unseeded one. A reset draws the
env's dispersion member, command and turbulence initial state from it, and each step the
turbulence and sensor noise. So neither steps nor autoresets call numpy's generators per
env, and an env's numbers do not depend on the batch it is in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from flexlaunch_env.model.layout import (
    ALPHA,
    EPS,
    EPS_DDOT,
    EPS_DOT,
    FULL_OBSERVATION_TAIL_NAMES,
    N_OUTPUTS,
    N_SENSOR_OUTPUTS,
    N_SIGNALS,
    Q_MEAS_OUTPUT,
    SENSED_OBSERVATION_NAMES,
    SIGNAL_NAMES,
    THETA,
    THETA_MEAS_OUTPUT,
    FloatArray,
    FullObservationTail,
    Output,
    Q,
    SensedObservation,
    eta_states,
)
from flexlaunch_env.model.statespace import LinearModel
from flexlaunch_env.model.vehicle import Vehicle, load_vehicle
from flexlaunch_env.sim import kernel, packing, task
from flexlaunch_env.sim.config import EnvConfig, PlantConfig, RewardWeights, TaskConfig, make_config
from flexlaunch_env.sim.noise import STATE_WORDS, seed_state, standard_normals, uniforms
from flexlaunch_env.sim.packing import BatchState, KernelData, Workspace, member_fields
from flexlaunch_env.sim.plant import actuator_limits, build_members, peak_station_columns
from flexlaunch_env.sim.simulator import StepReport
from flexlaunch_env.sim.threads import ThreadTuner, one_blas_thread
from flexlaunch_env.sim.turbulence import DrydenVertical, sigma_w_for

ALL_ROWS = slice(None)  # default row index of the per-env signal helpers


@dataclass(frozen=True)
class ControlSettings:
    """What a controller needs to know of the env it flies, from the env's one source (its
    options, else the vehicle file): the swivel angle of action 1.0 (the deflection limit), the
    rate limit, the control period and the gyro station (None: ideal sensors)."""

    action_scale_rad: float
    max_rate_rad_s: float
    dt_s: float
    x_gyro_m: float | None


@dataclass(frozen=True)
class Pose:
    """The deformed vehicle in the pitch plane, as both pictures draw it (``LauncherCore.pose``):
    the elastic axis u(x) (Eq. [13]) at stations ``x_m``, the pitch angle, and the thrust line's
    angle to the body axis (eps_T less the gimbal section's rotation), towards +Z."""

    x_m: FloatArray  # (n_nodes,)
    deflection_m: FloatArray  # (n_nodes,) u(x), bending modes
    theta_rad: float
    thrust_angle_rad: float
    x_gimbal_m: float
    x_gyro_m: float | None
    radius_m: float
    length_m: float
    nose_length_m: float


class StepResult(NamedTuple):
    """One step of a batch: observations, the output rows (layout.Output) per env, and
    the reward and episode-end flags as their own contiguous arrays."""

    observation: np.ndarray  # (n_env, observation_size) float32, a fresh buffer every step
    outputs: FloatArray  # (n_env, N_OUTPUTS): the signals, reward, terminated, truncated, broke_up
    reward: FloatArray  # (n_env,)
    terminated: np.ndarray  # (n_env,) bool
    truncated: np.ndarray  # (n_env,) bool

    @classmethod
    def from_outputs(cls, observation: np.ndarray, outputs: FloatArray) -> StepResult:
        return cls(
            observation,
            outputs,
            outputs[:, Output.REWARD].copy(),
            outputs[:, Output.TERMINATED] > 0.0,
            outputs[:, Output.TRUNCATED] > 0.0,
        )

    @property
    def broke_up(self) -> np.ndarray:
        return self.outputs[:, Output.BROKE_UP] > 0.0

    @property
    def signals(self) -> FloatArray:
        """(n_env, n_signals), columns named by SIGNAL_NAMES."""
        return self.outputs[:, :N_SIGNALS]

    def signal_dict(self) -> dict[str, FloatArray]:
        return dict(zip(SIGNAL_NAMES, self.signals.T, strict=True))


def pinned_members(plant: PlantConfig, n_envs: int) -> np.ndarray:
    """Each env's pinned member (``PlantConfig.dispersion_member``), -1 where resets draw it."""
    member = plant.dispersion_member
    if member is None:
        return np.full(n_envs, -1, dtype=np.int64)
    if isinstance(member, tuple):
        if len(member) != n_envs:
            raise ValueError(f"dispersion_member gives {len(member)} members for {n_envs} envs: give one per env, or one int")
        return np.array(member, dtype=np.int64)
    return np.full(n_envs, member, dtype=np.int64)


class LauncherCore:
    """n_env launchers of one configuration; all per-env arrays have leading dimension n_env."""

    def __init__(self, config: EnvConfig, n_envs: int, vehicle: Vehicle | None = None) -> None:
        if not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
        self.config = config
        self.n_envs = n_envs
        # The command schedule flat, (t_0 s, theta_0 rad, t_1, theta_1, ...) (task.scheduled_command_rad).
        self.schedule = np.array([(t_s, math.radians(deg)) for t_s, deg in config.task.command_schedule], dtype=float).reshape(-1)
        self.vehicle = vehicle if vehicle is not None else load_vehicle(config.plant.vehicle_file)
        self.limits = actuator_limits(self.vehicle, config.plant)
        self.action_scale_rad = self.limits.max_deflection_rad
        with one_blas_thread():
            self.members = build_members(self.vehicle, config.plant, self.limits)
        self.model: LinearModel = self.members[0].model
        self.simulator, self.loads = self.members[0].simulator, self.members[0].loads
        self.sensor_t = self.model.C.T.copy()
        self._setup_turbulence()
        n_x = self.model.n_states
        # Per-env arrays live packed in the compiled step's state; the attributes named in
        # _STATE_VIEWS are views into it, and every update writes through them in place.
        floats = np.zeros((n_envs, n_x + packing.N_EXTRA_COLUMNS))
        ints = np.zeros((n_envs, packing.N_INT_COLUMNS), dtype=np.int64)
        ints[:, packing.STEP_COUNT] = -1  # not reset yet
        ints[:, packing.PINNED_MEMBER] = pinned_members(config.plant, n_envs)
        self.state = BatchState(floats, ints, np.zeros((n_envs, STATE_WORDS), dtype=np.uint64))
        self._member_qbar_pa = np.array([m.model.vehicle.flight.dynamic_pressure_pa for m in self.members])
        self.kernel_data = self._kernel_data()
        self.workspace = self._workspace()
        self.thread_tuner = ThreadTuner.for_setting(config.threads)  # used from PARALLEL_FROM_ENVS envs on
        self._every_env_reset = False
        self._no_resets = np.zeros(n_envs, dtype=np.bool_)
        self._bind_state()

    @property
    def control_settings(self) -> ControlSettings:
        return ControlSettings(
            self.action_scale_rad, self.limits.max_rate_rad_s, self.config.plant.dt_s, self.model.config.x_gyro_m
        )

    _STATE_VIEWS = (
        "x",
        "gust",
        "previous_action",
        "limit_time_s",
        "onset_s",
        "amplitude_rad",
        "step_count",
        "member",
        "streams",
        "_serial_step",
        "_parallel_step",
    )

    def _bind_state(self) -> None:
        floats, ints, streams = self.state
        n_x = self.model.n_states
        self.x = floats[:, :n_x]
        self.gust = floats[:, n_x + packing.GUST_COLUMN : n_x + packing.GUST_COLUMN + 2]
        self.previous_action = floats[:, n_x + packing.PREVIOUS_ACTION_COLUMN]
        self.limit_time_s = floats[:, n_x + packing.LIMIT_TIME_COLUMN : n_x + packing.LIMIT_TIME_COLUMN + 2]
        self.onset_s = floats[:, n_x + packing.ONSET_COLUMN]
        self.amplitude_rad = floats[:, n_x + packing.AMPLITUDE_COLUMN]
        self.step_count = ints[:, packing.STEP_COUNT]
        self.member = ints[:, packing.MEMBER]
        self.streams = streams
        self._serial_step, self._parallel_step = kernel.bind_step(self.kernel_data, self.state, self.workspace)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the views (pickle would copy them apart from the state they view),
        without the scratch workspace (sized for this process's threads) and without the packed
        kernel data (its layout belongs to one version of kernel.py; rebuilt on unpickling), and
        without the turbulence filter (rebuilt from the config). A pickle loads in the version of
        flexlaunch that wrote it (module paths and attributes change between versions)."""
        dropped = {*self._STATE_VIEWS, "gust_model", "workspace", "kernel_data", "thread_tuner"}
        return {key: value for key, value in self.__dict__.items() if key not in dropped}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._setup_turbulence()
        self.kernel_data = self._kernel_data()  # packed for this version's kernel, whatever pickled it
        self.workspace = self._workspace()
        self.thread_tuner = ThreadTuner.for_setting(self.config.threads, clamp=True)  # timings of this process and machine
        self._bind_state()

    def _workspace(self) -> Workspace:
        loads = self.loads
        return Workspace.for_batch(
            self.n_envs,
            len(self.members),
            self.model.n_states,
            loads.eta_columns.size,
            self.kernel_data.layout[packing.LOADS, 2],  # the peak stations (peak_station_columns)
            self.config.plant.substeps,
        )

    def _kernel_data(self) -> KernelData:
        config, weights, gust = self.config, self.config.task.reward, self.gust_model
        columns, n_deflection = peak_station_columns([member.loads for member in self.members])
        member_matrices = [
            member_fields(member.simulator, member.loads.stacked[:, stations], member.loads.engine_inertia_kg_m2)
            for member, stations in zip(self.members, columns, strict=True)
        ]
        settings: dict[int, float] = {
            packing.ACTION_SCALE_RAD: self.action_scale_rad,
            packing.MAX_DEFLECTION_RAD: self.limits.max_deflection_rad,
            packing.MAX_RATE_RAD_S: self.limits.max_rate_rad_s,
            packing.DT_S: config.plant.dt_s,
            packing.SUBSTEPS: config.plant.substeps,
            packing.VELOCITY_M_S: self.vehicle.flight.velocity_m_s,
            packing.DIVERGENCE_RAD: math.radians(config.task.divergence_deg),
            packing.SENSOR_ANGLE_NOISE_RAD: config.plant.sensor_angle_noise_rad,
            packing.SENSOR_ANGLE_BIAS_RAD: config.plant.sensor_angle_bias_rad,
            packing.SENSOR_RATE_NOISE_RAD_S: config.plant.sensor_rate_noise_rad_s,
            packing.SENSOR_RATE_BIAS_RAD_S: config.plant.sensor_rate_bias_rad_s,
            packing.MAX_STEPS: config.max_steps,
            packing.FULL_OBSERVATION: float(config.task.observation == "full"),
            packing.USE_SCHEDULE: float(config.task.command == "schedule"),
            packing.N_DEFLECTION_STATIONS: n_deflection,
            packing.TERMINATION_PENALTY: weights.termination_penalty,
            packing.RANDOM_STEP: float(config.task.command == "random_step"),
            packing.RANDOM_STEP_MAX_DEG: config.task.random_step_max_deg,
            packing.RANDOM_ONSET_MAX_S: config.task.random_onset_max_s,
            packing.PITCH_COMMAND_RAD: math.radians(config.task.pitch_command_deg),
            **{packing.COST_WEIGHTS + k: value for k, value in enumerate(weights.cost_weights)},
        }
        schedule = self.schedule.reshape(-1, 2)
        expected_eta = eta_states(True, self.loads.eta_columns.size)
        if not np.array_equal(self.loads.eta_columns, expected_eta):
            raise ValueError(
                f"the compiled step expects modal displacements at states {expected_eta}, got {self.loads.eta_columns}"
            )
        return KernelData.pack(
            member_matrices,
            settings,
            (
                gust.transition.T.copy(),  # transposed for the compiled step's loops
                gust.noise_factor.T.copy(),
                gust.output.copy(),
                gust.stationary_factor,
            ),
            schedule,
        )

    # ------------------------------------------------------------------ turbulence
    def _setup_turbulence(self) -> None:
        sigma_w = sigma_w_for(self.config.plant.turbulence)
        self.sigma_w_m_s = sigma_w
        dryden = DrydenVertical(sigma_w_m_s=max(sigma_w, 1e-12), airspeed_m_s=self.vehicle.flight.velocity_m_s)
        discrete = dryden.discretize(self.config.plant.dt_s)
        # The one discrete Dryden filter of this batch: the numpy step propagates it, the compiled
        # step gets its matrices packed (``_kernel_data``).
        self.gust_model = discrete if sigma_w > 0 else discrete.silenced()

    # ------------------------------------------------------------------ reset
    def reset_rows(self, rows: np.ndarray, seeds: Sequence[int | None] | None = None) -> None:
        """Reset the given envs, all at once; a seed re-seeds that env's stream, None continues it."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.ndim != 1 or (rows.size and (rows.min() < 0 or rows.max() >= self.n_envs)):
            raise ValueError(f"rows must be indices in [0, {self.n_envs}), got {rows}")
        for position, row in enumerate(rows):
            seed = None if seeds is None else seeds[position]
            if seed is not None:
                self.streams[row] = seed_state(np.random.default_rng(seed))
        if self.config.backend == "compiled":
            kernel.reset_envs(self.kernel_data.shared, *self.state, len(self.members), rows)
            return
        streams = self.streams[rows]  # a copy: the draws below advance it, then it is written back
        config = self.config
        drawn = (uniforms(streams) * len(self.members)).astype(np.int64) if len(self.members) > 1 else 0
        pinned = self.state.ints[rows, packing.PINNED_MEMBER]
        self.member[rows] = np.where(pinned < 0, drawn, pinned)  # the draw is made either way (kernel._reset_row)
        self.x[rows] = 0.0
        self.step_count[rows] = 0
        self.previous_action[rows] = 0.0
        self.limit_time_s[rows] = 0.0
        if config.task.command == "random_step":
            amplitude_draw = uniforms(streams)
            onset_draw = uniforms(streams)
            amplitude_rad, onset_s = task.random_step(
                amplitude_draw, onset_draw, config.task.random_step_max_deg, config.task.random_onset_max_s
            )
            self.amplitude_rad[rows], self.onset_s[rows] = amplitude_rad, onset_s
        else:
            self.amplitude_rad[rows] = math.radians(config.task.pitch_command_deg)
            self.onset_s[rows] = 0.0
        standard = np.column_stack([standard_normals(streams), standard_normals(streams)])
        self.gust[rows] = standard @ self.gust_model.stationary_factor.T  # stationary Dryden state
        self.streams[rows] = streams

    def autoreset_rows(self, rows: np.ndarray, observation: np.ndarray, outputs: FloatArray) -> None:
        """Reset the given envs (their streams continue) and write their first observation and
        output rows (signals of the reset state, reward 0, no flags) into a step's buffers."""
        rows = np.asarray(rows, dtype=np.int64)
        self.reset_rows(rows)
        if self.config.backend == "compiled":
            floats, ints, _ = self.state
            kernel.write_reset_outputs(*self.kernel_data, floats, ints, rows, observation, outputs)
            return
        observation[rows] = self.initial_observation(rows)
        initial = self.initial_signals(rows)
        outputs[rows, :N_SIGNALS] = np.stack([initial[name] for name in SIGNAL_NAMES], axis=1)
        outputs[rows, N_SIGNALS:] = 0.0

    # ------------------------------------------------------------------ signals
    def time_s(self, rows: Any = ALL_ROWS) -> FloatArray:
        return self.step_count[rows].astype(np.float64) * self.config.plant.dt_s

    def command_rad(self, time_s: FloatArray, rows: Any = ALL_ROWS) -> FloatArray:
        if self.config.task.command == "schedule":
            return task.scheduled_command_rad(time_s, self.schedule)
        return task.step_command_rad(time_s, self.onset_s[rows], self.amplitude_rad[rows])

    def alpha_turb_rad(self, rows: Any = ALL_ROWS) -> FloatArray:
        """Section VI: Delta alpha_t = Delta w / u0."""
        return self.gust_m_s(rows) / self.vehicle.flight.velocity_m_s

    def gust_m_s(self, rows: Any = ALL_ROWS) -> FloatArray:
        """Vertical gust w per env; summed in the compiled step's order, so batch size does not round it."""
        gust = self.gust[rows]
        output = self.gust_model.output
        return gust[:, 0] * output[0] + gust[:, 1] * output[1]

    def _current_noise(self) -> FloatArray:
        """This step's standard normals (n_env, 4) from each env's stream, as the compiled step
        draws them: 2 for the turbulence, then the angle's and the rate's sensor noise (drawn only
        with sensor noise)."""
        gust = [standard_normals(self.streams), standard_normals(self.streams)]
        if self.config.plant.sensor_noisy:
            sensors = [standard_normals(self.streams), standard_normals(self.streams)]
        else:
            sensors = [np.zeros(self.n_envs), np.zeros(self.n_envs)]
        return np.column_stack([*gust, *sensors])

    def measurements(self, sensor_noise: FloatArray, exact: FloatArray | None = None, rows: Any = ALL_ROWS) -> FloatArray:
        """(theta_meas, q_meas), shape (n_rows, 2): each channel with its own bias and noise;
        ``sensor_noise`` (n_rows, 2) holds the standard normals of the two channels."""
        exact = self.x[rows] @ self.sensor_t if exact is None else exact
        plant = self.config.plant
        bias = np.array([plant.sensor_angle_bias_rad, plant.sensor_rate_bias_rad_s])
        noise = np.array([plant.sensor_angle_noise_rad, plant.sensor_rate_noise_rad_s])
        return task.measured(exact, bias, noise, sensor_noise)

    # ------------------------------------------------------------------ step
    def step(self, action: FloatArray, resetting: np.ndarray | None = None) -> StepResult:
        """Advance every env one control step under normalised actions (n_env,) float64.

        ``resetting`` (n_env,) bool marks envs to reset instead (the vector env's autoreset):
        their streams continue, their observation is the new episode's first, their output
        row the reset state's signals, with reward 0 and no flags."""
        if not self._every_env_reset:
            if (self.step_count < 0).any():
                raise RuntimeError("step() before every env of the batch was reset")
            self._every_env_reset = True
        if resetting is None:
            resetting = self._no_resets
        elif resetting.dtype != np.bool_ or resetting.shape != (self.n_envs,):
            raise ValueError(f"resetting must be a bool array of shape ({self.n_envs},), got {resetting.dtype} {resetting.shape}")
        if self.config.backend == "numpy":
            result = self._step_reference_resetting(action, resetting)
        else:
            result = self.step_compiled(action, resetting)
        if self.config.task.random_step_every_s > 0:
            self._next_levels(result, resetting)
        return result

    def _next_levels(self, result: StepResult, resetting: np.ndarray) -> None:
        """A random staircase (``random_step_every_s``): each flying env whose level has been held
        that long draws its next one (``task.next_random_level``) from its stream, from the next
        step on (the command is a step of the new level with its onset there), so a level lasts
        ``random_step_every_s`` plus one control step (the shipped staircase runs trained so)."""
        task_config = self.config.task
        time_s = self.time_s()
        due = (time_s + task.STEP_CLOCK_SLACK_S >= self.onset_s + task_config.random_step_every_s) & ~(
            result.terminated | result.truncated | resetting
        )
        rows = np.flatnonzero(due)
        if not rows.size:
            return
        streams = self.streams[rows]  # a copy: the draw advances it, then it is written back
        self.amplitude_rad[rows] = task.next_random_level(
            uniforms(streams), self.amplitude_rad[rows], task_config.random_step_max_deg
        )
        self.onset_s[rows] = time_s[rows] + self.config.plant.dt_s
        self.streams[rows] = streams

    def step_compiled(self, action: FloatArray, resetting: np.ndarray) -> StepResult:
        """The compiled step (``kernel.py``); equal to ``step_reference`` to round-off."""
        actions = np.ascontiguousarray(action, dtype=np.float64)
        if actions.shape != (self.n_envs,):  # the compiled code does not check its indices
            raise ValueError(f"actions have shape {actions.shape}; expected ({self.n_envs},)")
        n = self.n_envs
        result = StepResult(
            np.empty((n, self.observation_size), dtype=np.float32),
            np.empty((n, N_OUTPUTS)),
            np.empty(n),
            np.empty(n, dtype=np.bool_),
            np.empty(n, dtype=np.bool_),
        )
        if self._parallel_step is None:
            self._serial_step(actions, resetting, *result)
        else:
            self.thread_tuner.run(self._serial_step, self._parallel_step, actions, resetting, *result)
        return result

    def _step_reference_resetting(self, action: FloatArray, resetting: np.ndarray) -> StepResult:
        """The numpy step, then the resets: the resetting envs' streams skip the step."""
        rows = np.flatnonzero(resetting)
        streams = self.streams[rows]
        result = self.step_reference(action)
        if not rows.size:
            return result
        self.streams[rows] = streams
        self.autoreset_rows(rows, result.observation, result.outputs)
        return StepResult.from_outputs(result.observation, result.outputs)

    def step_reference(self, action: FloatArray) -> StepResult:
        """The numpy step: the simulator's full-state sub-steps, then loads, reward and signals."""
        config = self.config
        clipped = np.clip(action, -1.0, 1.0)
        eps_cmd = clipped * self.action_scale_rad
        alpha_turb = self.alpha_turb_rad()
        inputs = np.stack([eps_cmd, alpha_turb], axis=1)
        x_next, outputs, report = self._simulate(inputs)
        self.x[:] = x_next
        noise = self._current_noise()
        self.gust[:] = self.gust_model.propagate(self.gust, noise[:, :2])
        self.step_count += 1
        self.limit_time_s[:, 0] += report.time_on_deflection_limit_s
        self.limit_time_s[:, 1] += report.time_on_rate_limit_s
        time_s = self.time_s()
        command = self.command_rad(time_s)
        alpha_turb_next = self.alpha_turb_rad()
        loads = self.loads.evaluate(self.x, alpha_turb_next, outputs[:, N_SENSOR_OUTPUTS:])
        self._patch_member_qbar(loads, alpha_turb_next)
        error = command - self.x[:, THETA]
        load_fraction, engine_moment_n_m = loads["load_fraction"], loads["engine_moment_n_m"]
        cost = task.step_cost(
            error, clipped, self.previous_action, load_fraction, engine_moment_n_m, config.task.reward.cost_weights
        )
        finite = np.isfinite(self.x).all(axis=1)
        divergence_rad = math.radians(config.task.divergence_deg)
        terminated, truncated, broke_up = task.episode_end(
            finite, error, divergence_rad, load_fraction, self.step_count, config.max_steps
        )
        reward = task.reward(cost, terminated, config.task.reward.termination_penalty)
        self.previous_action[:] = clipped
        measured = self.measurements(noise[:, 2:4], outputs[:, :N_SENSOR_OUTPUTS])
        signals = self.signals(measured, command, eps_cmd, alpha_turb, loads, report)
        columns = [signals[name] for name in SIGNAL_NAMES] + [reward, terminated, truncated, broke_up]
        return StepResult.from_outputs(self.observation(measured, command), np.stack(columns, axis=1).astype(float))

    def _simulate(self, inputs: FloatArray) -> tuple[FloatArray, FloatArray, Any]:
        if len(self.members) == 1:
            return self.simulator.step(self.x, inputs)
        x_next = np.empty_like(self.x)
        outputs = np.empty((self.n_envs, self.simulator.outputs_t.shape[1]))
        deflection_time, rate_time = np.zeros(self.n_envs), np.zeros(self.n_envs)
        for index in np.unique(self.member):
            rows = np.nonzero(self.member == index)[0]
            x_rows, y_rows, report = self.members[index].simulator.step(self.x[rows], inputs[rows])
            x_next[rows], outputs[rows] = x_rows, y_rows
            deflection_time[rows], rate_time[rows] = report.time_on_deflection_limit_s, report.time_on_rate_limit_s
        return x_next, outputs, StepReport(deflection_time, rate_time)

    def observation(self, measured: FloatArray, command: FloatArray, rows: Any = ALL_ROWS) -> FloatArray:
        if self.config.task.observation == "sensed":
            theta_meas, q_meas = measured[:, THETA_MEAS_OUTPUT], measured[:, Q_MEAS_OUTPUT]
            columns = list(task.sensed_observation(command, theta_meas, q_meas, self.previous_action[rows]))
        else:
            tail = {
                FullObservationTail.GUST_STATE_1: self.gust[rows, 0],
                FullObservationTail.GUST_STATE_2: self.gust[rows, 1],
                FullObservationTail.THETA_CMD_RAD: command,
                FullObservationTail.PREVIOUS_ACTION: self.previous_action[rows],
            }
            columns = [*self.x[rows].T, *(tail[entry] for entry in FullObservationTail)]
        return np.stack(columns, axis=1).astype(np.float32)

    def initial_observation(self, rows: Any = ALL_ROWS) -> FloatArray:
        """Observations of the current (just reset) state of the given envs."""
        command = self.command_rad(self.time_s(rows), rows)
        no_noise = np.zeros((self.step_count[rows].size, N_SENSOR_OUTPUTS))  # the reset state reads bias only
        return self.observation(self.measurements(no_noise, rows=rows), command, rows)

    def _patch_member_qbar(self, loads: dict[str, FloatArray], alpha_turb: FloatArray, rows: Any = ALL_ROWS) -> None:
        """qbar alpha with each env's own (dispersed) dynamic pressure."""
        if len(self.members) > 1:
            loads["qbar_alpha_pa_rad"] = self._member_qbar_pa[self.member[rows]] * (self.x[rows, ALPHA] + alpha_turb)

    def initial_signals(self, rows: Any = ALL_ROWS) -> dict[str, FloatArray]:
        """The signals of the current (just reset) state of the given envs, as ``step`` reports
        them; no limits, zero swivel command."""
        zeros = np.zeros(self.step_count[rows].size)
        alpha_turb = self.alpha_turb_rad(rows)
        loads = self.loads.evaluate(self.x[rows], alpha_turb)  # the reset state has no deformation
        self._patch_member_qbar(loads, alpha_turb, rows)
        measured = self.measurements(np.zeros((zeros.size, N_SENSOR_OUTPUTS)), rows=rows)
        command = self.command_rad(self.time_s(rows), rows)
        return self.signals(measured, command, zeros, alpha_turb, loads, StepReport(zeros, zeros), rows)

    def signals(
        self,
        measured: FloatArray,
        command: FloatArray,
        eps_cmd: FloatArray,
        alpha_turb: FloatArray,
        loads: dict[str, FloatArray],
        report: Any,
        rows: Any = ALL_ROWS,
    ) -> dict[str, FloatArray]:
        x = self.x[rows].copy()  # a reset later in the step must not rewrite what this step reports
        return {
            "time_s": self.time_s(rows),
            "theta_rad": x[:, THETA],
            "theta_cmd_rad": command,
            "alpha_rad": x[:, ALPHA],
            "q_rad_s": x[:, Q],
            "theta_meas_rad": measured[:, THETA_MEAS_OUTPUT],
            "q_meas_rad_s": measured[:, Q_MEAS_OUTPUT],
            "eps_rad": x[:, EPS],
            "eps_dot_rad_s": x[:, EPS_DOT],
            "eps_ddot_rad_s2": x[:, EPS_DDOT],
            "eps_cmd_rad": eps_cmd,
            "alpha_turb_rad": alpha_turb,
            "gust_m_s": self.gust_m_s(rows),
            **loads,
            "time_on_deflection_limit_s": report.time_on_deflection_limit_s,
            "time_on_rate_limit_s": report.time_on_rate_limit_s,
            "cost_deflection_limit": (report.time_on_deflection_limit_s > 0).astype(float),
            "cost_rate_limit": (report.time_on_rate_limit_s > 0).astype(float),
            "cost_load": np.clip(loads["load_fraction"], 0.0, None),
        }

    def pose(self, row: int = 0) -> Pose:
        """The deformed vehicle of env ``row``, for pictures: the rgb frame and rerun draw it."""
        member = self.members[int(self.member[row])]
        model, state = member.model, self.x[row]
        eta = state[model.modal_slice][1::2]
        return Pose(
            x_m=model.modes.beam.x_nodes_m,
            deflection_m=member.loads.deflection_m(state[None, :])[0],  # bending modes, as the loads
            theta_rad=float(state[THETA]),
            thrust_angle_rad=float(state[EPS]) - float(member.gimbal_rotation @ eta),  # eps_T less the gimbal's rotation
            x_gimbal_m=self.vehicle.engine.gimbal_x_m,
            x_gyro_m=model.config.x_gyro_m,
            radius_m=self.vehicle.shell_radius_m,
            length_m=self.vehicle.length_m,
            nose_length_m=self.vehicle.aero.nose_length_m,
        )

    def observation_bounds(self) -> np.ndarray:
        """Symmetric bounds of the observation; episodes end (divergence) well inside them."""
        if self.config.task.observation == "sensed":
            bounds = {
                SensedObservation.THETA_ERROR_RAD: math.pi,
                SensedObservation.Q_MEAS_RAD_S: 20.0,
                SensedObservation.THETA_CMD_RAD: math.pi,
                SensedObservation.PREVIOUS_ACTION: 1.0,
            }
            return np.array([bounds[entry] for entry in SensedObservation], dtype=np.float32)
        return np.full(self.observation_size, 1e6, dtype=np.float32)

    @property
    def observation_size(self) -> int:
        if self.config.task.observation == "sensed":
            return len(SensedObservation)
        return self.model.n_states + len(FullObservationTail)

    def observation_names(self) -> tuple[str, ...]:
        if self.config.task.observation == "sensed":
            return SENSED_OBSERVATION_NAMES
        return (*self.model.state_names, *FULL_OBSERVATION_TAIL_NAMES)


__all__ = ["ControlSettings", "EnvConfig", "LauncherCore", "PlantConfig", "RewardWeights", "TaskConfig", "make_config"]

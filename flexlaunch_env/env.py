"""Gymnasium environments: ``FlexLaunch-v2`` and its native vector env."""

from __future__ import annotations

import math
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flexlaunch_env.model.layout import N_SIGNALS, SIGNAL_NAMES, Output
from flexlaunch_env.sim.core import ControlSettings, EnvConfig, LauncherCore, make_config


class FlexLaunchEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    Pitch-plane attitude control of the flexible PacAstro launcher at maximum dynamic
    pressure (t = 63 s), after Mooij & Gransden (IAC 2016). The plant is the linear model of
    Section V (rigid body, 3rd-order gimbal servo with deflection and rate limits, bending
    modes from a 43-node beam, propellant sloshing, Dryden turbulence), discretised exactly
    at the control rate. The task: follow a pitch command (the paper's 2 deg step by default)
    from gyro measurements that also see the vehicle's bending, without breaking it.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: commanded swivel angle eps_cmd / eps_max, eps_max the
    deflection limit (the vehicle file's engine.max_deflection_deg, 6 deg, or the
    ``max_deflection_deg`` option); ``env.unwrapped.control_settings`` gives it to controllers.
    Values outside [-1, 1] are clipped; NaN, inf or a wrong shape raise ``ValueError``.

    ## Observation Space

    ``observation="sensed"`` (default), float32 (4,), bounds (pi, 20, pi, 1):

    | index | name | unit |
    |---|---|---|
    | 0 | theta_cmd - theta_meas (pitch error as sensed) | rad |
    | 1 | q_meas (sensed pitch rate) | rad/s |
    | 2 | theta_cmd | rad |
    | 3 | previous action | - (normalised) |

    theta_meas and q_meas come from ideal centre-of-mass sensors or from gyros at x_gyro
    (Eqs. [53]-[54]), with optional noise and bias. ``observation="full"`` is privileged:
    every model state (names in ``env.unwrapped.observation_names``), the two Dryden states,
    theta_cmd and the previous action (bounds 1e6).

    ## Rewards

    Dimensionless, per step: ``exp(-c)`` in (0, 1] with
    ``c = w_t (e/1deg)^2 + w_e a^2 + w_r (a - a_prev)^2 + w_l (f/0.1)^2 + w_a (M_e/10 kN m)^2``:
    e the true pitch error, a the normalised action, f the structural load fraction
    (bending moment / yield moment), M_e = I_e eps_ddot the actuation moment; defaults
    w = (1, 0.01, 0.1, 0.1, 4) (``RewardWeights``); minus ``termination_penalty`` (100) on
    termination. A bounded positive reward makes surviving always worth more than diverging.
    ``info`` carries the physical signals and per-step safety costs (``cost_load``,
    ``cost_rate_limit``, ``cost_deflection_limit``) for custom or constrained RL.

    ## Starting State

    All perturbation states zero (trimmed flight at t = 63 s); turbulence drawn from its
    stationary distribution; the command from its schedule (random steps draw amplitude and
    onset from the env's generator).

    ## Episode End

    Terminated when |theta_cmd - theta| exceeds ``divergence_deg`` (30 deg) or a state is not
    finite (``info["termination"] = "diverged"``), or when the bending moment anywhere exceeds
    the yield moment of the section, sigma_yield pi r^2 t (``"break_up"``). Truncated at
    ``episode_length_s`` (10 s).

    ## Rendering

    ``render_mode="rgb_array"``: a (240, 640, 3) uint8 picture of the pitch plane with the
    elastic axis magnified ``render_exaggeration`` times (default 100), the shell outline,
    the thrust vector and the gyro station; works with Gymnasium's ``RecordVideo``. The thrust
    line turns with the gimbal section's rotation under the model's sign ``convention``.

    ## Arguments

    ``gym.make("FlexLaunch-v2", preset=None, **options)``; presets ``fig8`` ... ``fig16``
    are the paper's cases (Figs. 10-12, 13-14 and 15-16 are one case each), ``fig8_calm``,
    ``fig13_calm`` and ``fig15_calm`` the same without turbulence. The sloshing figures
    (10-12, 15-16) fly the spring-mass model, which reproduces Table 4's sloshing column (slosh
    modes 7.3 and 8.7 rad/s against 7.0 and 7.5); ``*_paper_sloshing`` twins fly the paper's
    lowered-stiffness method, which reproduces only its tuned 7.0 rad/s (next mode 39 rad/s).
    Options (unknown ones raise): n_bending_modes (4), sloshing ("mechanical" | "paper" |
    "none"), sensor ("gyro" | "ideal"), x_gyro_m (None: the vehicle file's sensors.gyro_x_m,
    21.5 m), convention ("physical" | "paper": the paper's sign reading, with the section
    rotation as +dphi/dx, behind its Figs. 13-14; a diagnostic), turbulence ("none" | "light" | "moderate" | "severe" | sigma_w
    in m/s), pitch_command_deg (2), command ("step" | "random_step" | "schedule"),
    command_schedule (((t_s, deg), ...)), random_step_max_deg, random_onset_max_s,
    random_step_every_s (0: one random step; > 0: a new random level this often, a staircase),
    episode_length_s (10), control_rate_hz (100), substeps (10), observation ("sensed" |
    "full"), sensor_angle_noise_rad, sensor_rate_noise_rad_s, sensor_angle_bias_rad,
    sensor_rate_bias_rad_s (each channel its own error), max_deflection_deg, max_rate_deg_s,
    structural_damping_ratio, divergence_deg, reward (RewardWeights), vehicle_file,
    dispersion (0: nominal; 1: q-bar +/-20 %, T +/-10 %, C_Na +/-10 %, C_ma +/-20 %, E +/-20 %,
    servo omega +/-10 %, zeta_s x 2^+/-1, uniform; at most 1.5), dispersion_pool (16 models,
    member 0 nominal; each reset picks one), dispersion_seed, dispersion_seeds (the pool's
    dispersed members one per seed instead: a Monte Carlo flight's model), dispersion_member
    (None: each reset draws; an int or one per env: that member is flown), backend ("compiled": one numba call per
    step; "numpy": the reference implementation, slower, equal to round-off), threads ("auto":
    a batch of 256 envs or more times its own steps and runs the fastest thread count, so a
    core held by another process does not stall it; or a fixed count in [1, usable CPUs]; the
    results are the same for every setting; ``flexlaunch_env.sim.threads``). Options come in
    three parts (``flexlaunch_env.sim.config``): the plant, the task, and how the batch runs.

    Seeding: ``reset(seed=s)`` seeds the env's xoshiro256++ stream, from which every reset
    (command, dispersion member, turbulence state) and every step (turbulence and sensor
    noise) draws; ``reset()`` continues it.

    ## Version History

    - v2: the pitch angle and the pitch rate have their own sensor errors
      (``sensor_angle_bias_rad``, ``sensor_rate_bias_rad_s``, ``sensor_angle_noise_rad``,
      ``sensor_rate_noise_rad_s``, independent draws), where v1's ``sensor_bias_rad`` and
      ``sensor_noise_rad`` added one value, and one draw, to the angle in rad and the rate in
      rad/s; those names now raise, naming the new ones. Without sensor errors v2 flies exactly
      as v1 (a policy trained on v1 without them flies v2 alike). Option ``threads``.
      ``gym.make("FlexLaunch-v1")`` raises ``DeprecatedEnv`` naming these changes.
    - v1: the sloshing liquid settles under the specific force (T - D)/m, not
      (T - D)/m - g sin(theta0): slosh modes 7.3 and 8.7 rad/s (were 6.0 and 7.2); the
      spring-mass analogue acts at the SP-106 pendulum hinge and keeps the liquid's centre of
      mass; the sloshing figure presets fly spring-mass sloshing (``*_paper_sloshing`` the
      paper's method); the gyro station comes from the vehicle file; option ``convention``.
      ``gym.make("FlexLaunch-v0")`` raises ``DeprecatedEnv`` naming these changes.
    - v0: initial release. Within v0 the noise streams changed twice (per-env xoshiro256++
      streams, then ziggurat normals): the same seed gives another turbulence realisation.
      The compiled step now fuses multiply-adds: trajectories differ from earlier v0 builds,
      and from CPUs without fma, by round-off only.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # noqa: RUF012 - Gymnasium declares it per instance

    @property
    def control_settings(self) -> ControlSettings:
        """Action scale, rate limit, control period and gyro station, for controllers (``for_env``)."""
        return self.core.control_settings

    def __init__(self, preset: str | None = None, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; available: {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.config = make_config(preset, **options)
        self.core = LauncherCore(self.config, 1)
        self.metadata = {**self.metadata, "render_fps": self.config.plant.control_rate_hz}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        bound = self.core.observation_bounds()
        self.observation_space = spaces.Box(-bound, bound, dtype=np.float32)
        self.observation_names = self.core.observation_names()
        self._core_seeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        # A seeded (or first) reset re-seeds the env's random stream; later ones continue it.
        reseed = seed is not None or not self._core_seeded
        self.core.reset_rows(np.array([0]), [_child_seed(self.np_random) if reseed else None])
        self._core_seeded = True
        return self.core.initial_observation()[0], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        result = self.core.step(validate_single_action(action))
        observation, values = result.observation, result.outputs[0].tolist()  # OUTPUT_NAMES
        info: dict[str, Any] = dict(zip(SIGNAL_NAMES, values[:N_SIGNALS], strict=True))
        terminated, truncated = values[Output.TERMINATED] > 0.0, values[Output.TRUNCATED] > 0.0
        if terminated:
            info["termination"] = "break_up" if values[Output.BROKE_UP] > 0.0 else "diverged"
        return observation[0], values[Output.REWARD], terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: (240, 640, 3) uint8, deflection magnified by ``render_exaggeration``."""
        if self.render_mode != "rgb_array":
            return None
        from flexlaunch_env.model.layout import EPS, THETA
        from flexlaunch_env.tools.render import launcher_frame

        core = self.core
        caption = (
            f"t = {float(core.time_s()[0]):.2f} s   theta = {math.degrees(core.x[0, THETA]):+.2f} deg"
            f"   eps = {math.degrees(core.x[0, EPS]):+.2f} deg"
        )
        return launcher_frame(core.pose(0), self.config.render_exaggeration, caption=caption)


TERMINATION_LABELS = np.array(["", "diverged", "break_up"])  # info["termination"] by code


def _child_seed(generator: np.random.Generator) -> int:
    """A seed for the core's per-env generator, drawn from the env's np_random."""
    return int(generator.integers(0, 2**63 - 1))


def validate_single_action(action: Any) -> np.ndarray:
    """``validate_actions(action, 1)``, with a fast path for the usual (1,) float array."""
    if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
        value = float(action[0])
        if math.isfinite(value):
            return np.array([value])
    return validate_actions(action, 1)


def validate_actions(action: Any, n_envs: int) -> np.ndarray:
    """Actions as a float array (n_envs,); None, a complex, string or object action, NaN, inf
    or a wrong shape raise ValueError."""
    if action is None:
        raise ValueError("action is None; expected a float array in [-1, 1] (the normalised swivel command)")
    raw = np.asarray(action)
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"action of dtype {raw.dtype} ({type(action).__name__}); expected real numbers in [-1, 1]")
    array = raw.astype(np.float64, copy=False)
    expected = (1,) if n_envs == 1 else (n_envs, 1)
    if array.shape != expected and not (n_envs == 1 and array.shape in {(), (1, 1)}) and array.shape != (n_envs,):
        raise ValueError(f"action has shape {array.shape}; expected {expected}")
    flat = array.reshape(n_envs)
    if not math.isfinite(float(flat @ flat)) and not np.all(np.isfinite(flat)):  # one product first: cheap when finite
        raise ValueError(f"action contains NaN or inf: {flat[~np.isfinite(flat)][:4]}")
    return flat


class FlexLaunchVectorEnv(VectorEnv):
    """Native batched ``FlexLaunch-v2``: same dynamics, rewards and seeding as N single envs.

    Sub-env i reset with seed s behaves exactly as ``gym.make("FlexLaunch-v2")`` reset with
    seed s (its core generator is seeded from the same child seed). Autoreset: next step
    (Gymnasium's default): after an episode ends, the next ``step`` resets that sub-env and
    returns its first observation with reward 0, and ``info`` carries the reset state's
    signals (t = 0) with no termination label. From 256 envs on, the step runs on several
    threads; ``threads="auto"`` (default) chooses their number by timing, ``threads=n`` fixes it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    @property
    def control_settings(self) -> ControlSettings:
        """Action scale, rate limit, control period and gyro station, for controllers (``for_env``)."""
        return self.core.control_settings

    def __init__(self, num_envs: int = 1, preset: str | None = None, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r} is not supported by the vector env")
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        num_envs = int(num_envs)  # numpy integers too
        self.config: EnvConfig = make_config(preset, **options)
        self.num_envs = num_envs
        self.core: LauncherCore = LauncherCore(self.config, num_envs)
        every_env = np.ones(num_envs, dtype=bool)  # the info mask of a key every env has (Gymnasium's "_key")
        every_env.flags.writeable = False
        self._signal_masks: dict[str, np.ndarray] = {f"_{name}": every_env for name in SIGNAL_NAMES}
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        bound = self.core.observation_bounds()
        self.single_observation_space = spaces.Box(-bound, bound, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.observation_names = self.core.observation_names()
        self._autoreset: np.ndarray = np.zeros(num_envs, dtype=bool)
        self._env_generators: list[np.random.Generator] = [np.random.default_rng() for _ in range(num_envs)]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got {type(options).__name__} {options!r}")
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            _seed_value(seed)  # non-negative
            seeds = [int(seed) + i for i in range(self.num_envs)]
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(int(seed))  # as VectorEnv.reset
        elif isinstance(seed, list | tuple | np.ndarray):
            if len(seed) != self.num_envs:
                raise ValueError(f"got {len(seed)} seeds for {self.num_envs} envs")
            seeds = [None if value is None else _seed_value(value) for value in seed]
        else:
            raise ValueError(f"seed must be None, an integer or one integer (or None) per env, got {seed!r}")
        first = not hasattr(self, "_seeded")
        child: list[int | None] = []
        for row, value in enumerate(seeds):  # as N single envs: seeded or first resets re-seed
            if value is not None or first:
                self._env_generators[row], _ = gym.utils.seeding.np_random(value)
            child.append(_child_seed(self._env_generators[row]) if value is not None or first else None)
        self._seeded = True
        self.core.reset_rows(np.arange(self.num_envs), child)
        self._autoreset[:] = False
        return self.core.initial_observation(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        result = self.core.step(validate_actions(actions, self.num_envs), self._autoreset)  # resets in the step
        observation, reward, terminated, truncated = result.observation, result.reward, result.terminated, result.truncated
        info: dict[str, Any] = {**result.signal_dict(), **self._signal_masks}  # Gymnasium's "_key" masks
        if terminated.any():  # the reset rows carry no flag, hence no label
            codes = terminated.view(np.int8) + result.broke_up.view(np.int8)  # 0, 1 diverged, 2 break-up
            info["termination"] = TERMINATION_LABELS.take(codes)
            info["_termination"] = terminated.copy()
        self._autoreset = terminated | truncated
        return observation, reward, terminated, truncated, info


def _seed_value(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"a seed must be a non-negative integer or None, got {value!r}")
    return int(value)


def fly_episode(controller: Any, env: Any, seed: int | None) -> dict[str, Any]:
    """One episode of a single env under ``controller`` (bound to it first), reset with ``seed``;
    returns the last step's info."""
    controller = bind_controller(controller, env)
    observation, _ = env.reset(seed=seed)
    state, start = None, np.array([True])
    terminated = truncated = False
    info: dict[str, Any] = {}
    while not (terminated or truncated):
        action, state = controller.predict(observation, state, start)
        start = np.array([False])
        observation, _, terminated, truncated, info = env.step(action)
    return info


def bind_controller(controller: Any, env: Any) -> Any:
    """``controller.for_env(env)`` where the controller has one (PD laws take the env's action
    scale and control period from ``env.unwrapped.control_settings``), else the controller as is
    (a trained policy acts in the normalised units it was trained in)."""
    bind = getattr(controller, "for_env", None)
    return controller if bind is None else bind(env)

"""flexlaunch: the aeroelastic launch-vehicle control problem of Mooij & Gransden (IAC 2016).

``model/``: data file -> beam FE -> modes -> state space -> linear analysis; ``sim/``: the
simulator, the task and the compiled batch step; ``tools/``: reproduce, figures, speed, rerun.
The Gymnasium envs ``FlexLaunchEnv`` and ``FlexLaunchVectorEnv`` (``env``, loaded on first use,
so the model imports without them) are registered as ``FlexLaunch-v2``.
"""

from typing import TYPE_CHECKING, NoReturn

from flexlaunch_env.model.modes import ModalData, compute_modes
from flexlaunch_env.model.statespace import LinearModel, ModelConfig, build_linear_model
from flexlaunch_env.model.vehicle import Vehicle, load_vehicle

__all__ = [
    "FlexLaunchEnv",
    "FlexLaunchVectorEnv",
    "LinearModel",
    "ModalData",
    "ModelConfig",
    "Vehicle",
    "build_linear_model",
    "compute_modes",
    "load_vehicle",
]


if TYPE_CHECKING:
    from flexlaunch_env.env import FlexLaunchEnv, FlexLaunchVectorEnv


def __dir__() -> list[str]:
    return sorted({*globals(), "FlexLaunchEnv", "FlexLaunchVectorEnv"})


def __getattr__(name: str) -> object:
    """The Gymnasium classes on first use, so the model layers import without gymnasium's env."""
    if name in ("FlexLaunchEnv", "FlexLaunchVectorEnv"):
        from flexlaunch_env import env

        return getattr(env, name)
    raise AttributeError(f"module 'flexlaunch_env' has no attribute {name!r}")


__version__ = "0.1.0"


V1_RETIRED = (
    "FlexLaunch-v1 is retired: its sensor options changed, use FlexLaunch-v2. Changes in v2: the pitch "
    "angle and the pitch rate have their own bias and noise (sensor_angle_bias_rad, sensor_rate_bias_rad_s, "
    "sensor_angle_noise_rad, sensor_rate_noise_rad_s; independent draws) where v1's sensor_bias_rad and "
    "sensor_noise_rad added one value, and one draw, to both; without sensor errors v2 flies as v1; new "
    "option threads."
)
V0_RETIRED = (
    "FlexLaunch-v0 is retired: its dynamics changed, use FlexLaunch-v2. Changes in v1: propellant "
    "settles under the specific force (T - D)/m, not (T - D)/m - g sin(theta0) (slosh modes 7.3 and "
    "8.7 rad/s, were 6.0 and 7.2); the spring-mass slosh analogue acts at the SP-106 pendulum hinge and "
    "keeps the liquid's centre of mass; the figure presets fig10-12 and fig15-16 use spring-mass "
    "sloshing (the paper's lowered-stiffness method: *_paper_sloshing); the gyro station defaults to "
    "the vehicle file's sensors.gyro_x_m; new option convention ('physical' | 'paper'). " + V1_RETIRED
)


def retired_v0(*args: object, **kwargs: object) -> NoReturn:
    """The entry point of FlexLaunch-v0: an error naming v2 and what changed."""
    import gymnasium

    raise gymnasium.error.DeprecatedEnv(V0_RETIRED)


def retired_v1(*args: object, **kwargs: object) -> NoReturn:
    """The entry point of FlexLaunch-v1: an error naming v2 and what changed."""
    import gymnasium

    raise gymnasium.error.DeprecatedEnv(V1_RETIRED)


def _register_envs() -> None:
    """Register FlexLaunch-v2 with Gymnasium (and v0, v1 as errors naming v2); the physics
    modules themselves never import gymnasium."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a core dependency
        return
    if "FlexLaunch-v2" not in gymnasium.registry:
        gymnasium.register(
            id="FlexLaunch-v2",
            entry_point="flexlaunch_env.env:FlexLaunchEnv",
            vector_entry_point="flexlaunch_env.env:FlexLaunchVectorEnv",
            disable_env_checker=False,
        )
    for version in (0, 1):
        if f"FlexLaunch-v{version}" not in gymnasium.registry:
            retired = f"flexlaunch_env:retired_v{version}"
            gymnasium.register(id=f"FlexLaunch-v{version}", entry_point=retired, vector_entry_point=retired)


_register_envs()

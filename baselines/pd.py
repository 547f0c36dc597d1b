"""The paper's PD law on the sensed pitch error and rate (Section VI).

eps_cmd = Kp (theta_cmd - theta_meas) - Kd q_meas, normalised by eps_max for the env's action.
Gains: Kp = 4, Kd = 1.2 s for the rigid vehicle with an ideal actuator, and Kp = 2.8,
Kd = 0.9 s with the servo (the env always has the servo, so ``paper_pd()`` uses the latter).
``for_env(env)`` takes eps_max from the env it flies (its ``control_settings``), so the loop gain
in rad/rad is the same whatever the env's deflection limit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexlaunch_env.model.layout import SensedObservation

THETA_ERROR, Q_MEAS = SensedObservation.THETA_ERROR_RAD, SensedObservation.Q_MEAS_RAD_S


@dataclass(frozen=True)
class PDController:
    """Proportional-derivative attitude law with SB3's ``predict`` signature."""

    kp: float = 2.8
    kd_s: float = 0.9
    max_deflection_rad: float | None = None  # the env's action scale, set by for_env
    name: str = "PD (paper, Kp 2.8, Kd 0.9 s)"
    observes: str = "sensed pitch error and rate"

    def for_env(self, env: Any) -> PDController:
        """This law scaled to the env's action: eps_max from ``env.unwrapped.control_settings``."""
        return replace(self, max_deflection_rad=env.unwrapped.control_settings.action_scale_rad)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) for one observation (4,) or a batch (n, 4); stateless, so ``state`` passes through."""
        scale = _bound_scale(self)
        obs = np.asarray(observation, dtype=np.float64)
        batch = obs.reshape(-1, obs.shape[-1])
        command = self.kp * batch[:, THETA_ERROR] - self.kd_s * batch[:, Q_MEAS]
        action = np.clip(command / scale, -1.0, 1.0).astype(np.float32)[:, None]
        return (action[0] if obs.ndim == 1 else action), state


def _bound_scale(controller: Any) -> float:
    """The action scale (rad) of the env the controller was bound to; unbound, a clear error
    rather than a guessed 6 deg."""
    if controller.max_deflection_rad is None:
        raise ValueError(
            f"{type(controller).__name__} is not bound to an env: fly controller.for_env(env) "
            "(or flexlaunch_env.env.bind_controller), which takes the action scale from the env"
        )
    return float(controller.max_deflection_rad)


def paper_pd() -> PDController:
    return PDController()

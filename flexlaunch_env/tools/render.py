"""The deformed launcher drawn as an RGB image (Pillow), for ``render_mode="rgb_array"``.

The picture is in the pitch plane: x (base left, nose right) rotated by the perturbation
pitch angle theta, the elastic axis u(x) (Eq. [13]) magnified by ``exaggeration``, the shell
outline at +/- r about it, the thrust vector at the gimbal turned by eps_T plus the local
section rotation, and the gyro station, with a legend and a caption (time, pitch, swivel). The
deflection drawn is the bending modes' (slosh modes move liquid, not structure; see
``loads.py``). Lines are drawn at SUPERSAMPLE times the size and reduced by block averages
(anti-aliased); the whole picture, thrust vector included, stays inside the frame.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from flexlaunch_env.model.layout import FloatArray
from flexlaunch_env.sim.core import Pose

BACKGROUND = (250, 250, 250)
AXIS_GREY = (170, 170, 170)
BODY_BLUE = (40, 80, 160)
THRUST_ORANGE = (230, 120, 20)
GYRO_RED = (200, 30, 30)
TEXT = (40, 40, 40)
SUPERSAMPLE = 2
THRUST_LENGTH = 0.12  # of the vehicle length
MARGIN = 0.04  # of the width, each side


def launcher_frame(pose: Pose, exaggeration: float, size: tuple[int, int] = (240, 640), caption: str | None = None) -> np.ndarray:
    """RGB image (height, width, 3) uint8 of one pose, the elastic axis magnified ``exaggeration`` times."""
    height, width = size
    k = SUPERSAMPLE
    image = Image.new("RGB", (width * k, height * k), BACKGROUND)
    draw = ImageDraw.Draw(image)
    x_m, length_m, radius_m, nose_m = pose.x_m, pose.length_m, pose.radius_m, pose.nose_length_m
    span_m = length_m * (1.0 + THRUST_LENGTH)  # the thrust vector trails the base
    scale = (1.0 - 2.0 * MARGIN) * width * k / span_m  # px per m
    centre = np.array([width * k / 2.0, height * k * 0.55])
    mid_m = length_m / 2.0 - THRUST_LENGTH * length_m / 2.0  # the drawing's middle, in body x
    theta = pose.theta_rad
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])

    def to_px(x: FloatArray, z: FloatArray) -> list[tuple[float, float]]:
        # Body x to the right, Z (down) to the image's down; theta nose-up turns the nose upwards.
        body = np.stack([x - mid_m, -z], axis=1) @ rotation.T
        points = centre + scale * np.stack([body[:, 0], -body[:, 1]], axis=1)
        return [(float(a), float(b)) for a, b in points]

    draw.line(to_px(np.array([0.0, length_m]), np.zeros(2)), fill=AXIS_GREY, width=k)
    bent = exaggeration * pose.deflection_m
    slope = np.gradient(bent, x_m)
    normal_scale = 1.0 / np.sqrt(1.0 + slope**2)
    # Outline radius: the cylinder, tapering over the nose (drawing only; the beam keeps r).
    taper = np.clip((length_m - x_m) / nose_m, 0.15, 1.0) if nose_m > 0 else np.ones_like(x_m)
    local_radius = radius_m * taper
    for side in (-1.0, 1.0):
        shell_x = x_m - side * local_radius * slope * normal_scale
        shell_z = bent + side * local_radius * normal_scale
        draw.line(to_px(shell_x, shell_z), fill=BODY_BLUE, width=2 * k, joint="curve")
    draw.line(to_px(x_m, bent), fill=BODY_BLUE, width=k, joint="curve")
    thrust_m = THRUST_LENGTH * length_m
    base_z = float(bent[0])
    turn = pose.thrust_angle_rad
    tail = to_px(np.array([-thrust_m * math.cos(turn)]), np.array([base_z - thrust_m * math.sin(turn)]))[0]
    nozzle = to_px(np.array([0.0]), np.array([base_z]))[0]
    draw.line([tail, nozzle], fill=THRUST_ORANGE, width=3 * k)
    if pose.x_gyro_m is not None:
        gyro = to_px(np.array([pose.x_gyro_m]), np.array([float(np.interp(pose.x_gyro_m, x_m, bent))]))[0]
        r = 4 * k
        draw.rectangle([gyro[0] - r, gyro[1] - r, gyro[0] + r, gyro[1] + r], outline=GYRO_RED, width=2 * k)
    _legend(draw, k, width, exaggeration, caption)
    return np.asarray(image.reduce(k), dtype=np.uint8)  # box-filtered k x k blocks: the anti-aliasing


@functools.lru_cache(maxsize=4)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _legend(draw: ImageDraw.ImageDraw, k: int, width: int, exaggeration: float, caption: str | None) -> None:
    font = _font(11 * k)
    x, y, step = 8 * k, 6 * k, 15 * k
    entries = (
        (BODY_BLUE, f"shell and elastic axis (deflection x{exaggeration:g})"),
        (THRUST_ORANGE, "thrust line (trailing the nozzle)"),
        (GYRO_RED, "gyro station"),
    )
    for row, (color, text) in enumerate(entries):
        top = y + row * step
        draw.line([(x, top + 6 * k), (x + 18 * k, top + 6 * k)], fill=color, width=3 * k)
        draw.text((x + 24 * k, top), text, fill=TEXT, font=font)
    if caption:
        draw.text((width * k - 8 * k, y), caption, fill=TEXT, font=font, anchor="ra")


def write_frames_figure(path: str, preset: str = "fig15", times_s: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0)) -> None:
    """Frames of the paper's PD flying ``preset`` at ``times_s``, stacked into one PNG (the
    README's picture): ``python -m flexlaunch_env.tools.render docs/rgb_frames.png``."""
    import gymnasium as gym

    import flexlaunch_env  # noqa: F401 - registers the env
    from baselines.pd import PDController

    env = gym.make("FlexLaunch-v2", preset=preset, render_mode="rgb_array", episode_length_s=max(times_s) + 0.01)
    controller = PDController().for_env(env)
    observation, _ = env.reset(seed=0)
    frames: list[np.ndarray] = []
    step, dt_s = 0, env.unwrapped.config.plant.dt_s  # type: ignore[attr-defined]
    for time_s in times_s:
        while step * dt_s < time_s - 1e-9:
            observation, *_ = env.step(controller.predict(observation)[0])
            step += 1
        frame = env.render()
        assert isinstance(frame, np.ndarray)
        frames.append(frame)
    Image.fromarray(np.vstack(frames)).save(path)


if __name__ == "__main__":
    import sys

    write_frames_figure(sys.argv[1] if len(sys.argv) > 1 else "docs/rgb_frames.png")


__all__ = ["launcher_frame", "write_frames_figure"]

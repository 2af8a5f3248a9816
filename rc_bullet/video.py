"""Headless pictures and videos of nominal episodes (PyBullet's Tiny renderer, Pillow).

GIF needs only Pillow. MP4 needs imageio with its ffmpeg plugin (``pip install
imageio[ffmpeg]``); without it the error says so.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from rc_bullet.files import atomic_write, umask_mode
from rc_bullet.rollout import episode_rng, outcome_label
from rc_bullet.sim import Camera
from rc_bullet.skills import run_plan
from rc_bullet.tasks import Task

CAMERAS = {
    "pick-place": Camera(target=(0.5, 0.0, 0.1), distance=1.3, yaw=-70.0, pitch=-35.0),
    "shelf": Camera(target=(0.8, 0.05, 0.1), distance=1.2, yaw=-140.0, pitch=-28.0),
    "cluttered-shelf": Camera(target=(0.8, 0.05, 0.1), distance=1.2, yaw=-140.0, pitch=-28.0),
}


def record_episode(
    task: Task, seed: int, episode: int = 0, every: int = 2, size: tuple[int, int] = (400, 300)
) -> tuple[list[np.ndarray], str]:
    """Frames (RGB uint8) of nominal episode ``episode`` of seed ``seed``, one every ``every``
    control steps, and its outcome label ("success", a failure type or "no-goal")."""
    cam = CAMERAS[task.name]
    cam = Camera(cam.target, cam.distance, cam.yaw, cam.pitch, cam.fov, size[0], size[1])
    frames: list[np.ndarray] = []

    def grab(t: Task) -> None:
        if t.steps % every == 0:
            frames.append(t.world.render(cam))

    task.reset(episode_rng(seed, episode))
    frames.append(task.world.render(cam))
    task.observers.append(grab)
    try:
        result = run_plan(task)
    finally:
        task.observers.remove(grab)
    for _ in range(5):  # hold the last picture a moment
        frames.append(task.world.render(cam))
    return frames, outcome_label(result)


def write_video(frames: list[np.ndarray], out: str | Path, fps: float = 10.0) -> Path:
    """Write ``frames`` as a GIF or MP4 (by suffix), atomically."""
    out = Path(out)
    suffix = out.suffix.lower()
    if not frames:
        raise ValueError("no frames to write")
    if suffix == ".gif":
        images = [Image.fromarray(f) for f in frames]
        buf = io.BytesIO()
        images[0].save(
            buf,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        )
        atomic_write(out, buf.getvalue())
    elif suffix == ".mp4":
        try:
            import imageio.v3 as iio
        except ImportError:
            raise ValueError(
                "writing .mp4 needs imageio with ffmpeg: pip install 'imageio[ffmpeg]'; "
                "or write a .gif"
            ) from None
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.tmp", suffix=".mp4")
        os.close(fd)
        try:
            iio.imwrite(tmp, np.stack(frames), fps=fps)
            os.chmod(tmp, umask_mode())
            os.replace(tmp, out)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    else:
        raise ValueError(f"unknown video format {out.suffix!r}: use .gif or .mp4")
    return out


def write_png(frame: np.ndarray, out: str | Path) -> Path:
    """Write one frame as a PNG, atomically."""
    from rc_bullet.scenegen import png_bytes

    atomic_write(Path(out), png_bytes(frame))
    return Path(out)


__all__ = ["CAMERAS", "record_episode", "write_png", "write_video"]

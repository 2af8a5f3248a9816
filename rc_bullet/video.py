"""Headless pictures and videos of episodes (PyBullet's Tiny renderer, Pillow): nominal ones,
and recoveries, where each frame is labelled with what is running (the nominal skill, the
detected failure, the policy's action, the outcome).

GIF needs only Pillow. MP4 needs imageio with its ffmpeg plugin (``pip install
imageio[ffmpeg]``); without it the error says so.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from rc_bullet.config import EnvConfig
from rc_bullet.envs import RecoveryMDP, run_recovery
from rc_bullet.episodes import begin_recovery, episode_rng, noise_seed_after, outcome_label
from rc_bullet.files import atomic_path, atomic_write
from rc_bullet.skills import run_plan
from rc_bullet.tasks import Task
from rc_bullet.types import Camera


def record_episode(
    task: Task, seed: int, episode: int = 0, every: int = 2, size: tuple[int, int] = (400, 300)
) -> tuple[list[np.ndarray], str]:
    """Frames (RGB uint8) of nominal episode ``episode`` of seed ``seed``, one every ``every``
    control steps, and its outcome label ("success", a failure type or "no-goal")."""
    cam = task.camera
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


_COLORS = {"nominal": (255, 255, 255), "failure": (255, 80, 60), "policy": (255, 220, 60),
           "success": (90, 230, 90), "fail": (255, 80, 60)}  # fmt: skip


def _font(height: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=max(10, height // 22))
    except TypeError:  # Pillow < 10.1 has only the fixed bitmap font
        return ImageFont.load_default()


def annotate(frame: np.ndarray, text: str, kind: str) -> np.ndarray:
    """``frame`` with ``text`` on a dark band at the top, coloured by ``kind``."""
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    band = max(14, img.height // 12)
    draw.rectangle((0, 0, img.width, band), fill=(20, 20, 20))
    draw.text((6, 2), text, fill=_COLORS.get(kind, (255, 255, 255)), font=_font(img.height))
    return np.asarray(img)


def record_recovery(
    task: Task,
    rng: np.random.Generator,
    act: Callable[[np.ndarray], int],
    mode: str,
    env: EnvConfig,
    finish: Callable[[np.ndarray], int] | None = None,
    every: int = 2,
    size: tuple[int, int] = (400, 300),
) -> tuple[list[np.ndarray], dict]:
    """Frames of one episode drawn from ``rng`` (as ``rc-bullet evaluate`` draws it): the
    nominal plan, the failure the detector reports, then the policy ``act`` (observation ->
    action index of the ``mode`` MDP) to the end, each frame labelled. Returns the frames and
    ``{"nominal": outcome, "actions": [names], "recovered": bool | None}``."""
    cam = task.camera
    cam = Camera(cam.target, cam.distance, cam.yaw, cam.pitch, cam.fov, size[0], size[1])
    frames: list[np.ndarray] = []
    label = {"text": "", "kind": "nominal"}

    def shot(n: int = 1) -> None:
        picture = annotate(task.world.render(cam), label["text"], label["kind"])
        frames.extend([picture] * n)

    def grab(t: Task) -> None:
        if label["kind"] == "nominal":
            label["text"] = f"nominal: {t.current_skill}"
        if t.steps % every == 0:
            shot()

    task.reset(rng)
    label["text"] = "nominal plan"
    shot(3)
    task.observers.append(grab)
    summary: dict = {"actions": [], "recovered": None}
    try:
        result = run_plan(task)
        summary["nominal"] = outcome_label(result)
        if result.failure is None:
            label.update(text=f"nominal: {summary['nominal']}", kind="success"
                         if result.success else "fail")  # fmt: skip
        else:
            f = result.failure
            label.update(text=f"FAILURE detected: {f.type} during {f.skill}", kind="failure")
            shot(8)
            noise_seed = noise_seed_after(result, rng)
            assert noise_seed is not None
            begin_recovery(task, noise_seed)
            mdp = RecoveryMDP(task, env, mode)  # type: ignore[arg-type]

            def labelled(obs: np.ndarray) -> int:  # the policy, each action put on the frames
                a = int(act(obs))
                name = mdp.action_names[a].replace("option:", "option ")
                summary["actions"].append(name)
                label.update(text=f"policy {len(summary['actions'])}: {name}", kind="policy")
                shot(2)
                return a

            def labelled_finish(state: np.ndarray) -> int:
                assert finish is not None
                k = finish(state)
                label.update(text=f"budget spent: nominal from {task.skill_names[k]}")
                return k

            success = run_recovery(mdp, labelled, labelled_finish if finish else None).success
            summary["recovered"] = bool(success)
            label.update(text="recovered: task done" if success else "not recovered",
                         kind="success" if success else "fail")  # fmt: skip
    finally:
        task.observers.remove(grab)
    shot(10)  # hold the outcome
    return frames, summary


def contact_sheet(frames: list[np.ndarray], n: int = 9, columns: int = 3) -> np.ndarray:
    """``n`` frames sampled evenly over the episode, tiled ``columns`` wide."""
    if not frames:
        raise ValueError("no frames")
    picks = [frames[round(i * (len(frames) - 1) / max(n - 1, 1))] for i in range(n)]
    h, w = picks[0].shape[:2]
    rows = -(-n // columns)
    sheet = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for i, f in enumerate(picks):
        r, c = divmod(i, columns)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = f[..., :3]
    return sheet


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
        with atomic_path(out, suffix=".mp4") as tmp:
            iio.imwrite(tmp, np.stack(frames), fps=fps)
    else:
        raise ValueError(f"unknown video format {out.suffix!r}: use .gif or .mp4")
    return out


def write_png(frame: np.ndarray, out: str | Path) -> Path:
    """Write one frame as a PNG, atomically."""
    from rc_bullet.scenegen import png_bytes

    atomic_write(Path(out), png_bytes(frame))
    return Path(out)


__all__ = [
    "annotate",
    "contact_sheet",
    "record_episode",
    "record_recovery",
    "write_png",
    "write_video",
]

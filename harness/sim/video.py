"""Offscreen video of a replay: top view, obstacles, the tip's trace and a time stamp.

Rendering runs in a child process (``python -m harness.sim.video_child``) because MuJoCo
picks its GL backend from MUJOCO_GL when it is first imported: the parent tries EGL (Mesa
renders it on the CPU), then OSMesa, and otherwise skips only the video, saying why in one
line.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from harness.core.atomic import write_atomic

__all__ = ["VideoOutcome", "render_frames", "render_videos", "save_gif"]

WIDTH, HEIGHT, FPS = 640, 480, 30
GL_FAILED = 3  # exit status of the child when its GL backend cannot start
BACKENDS = ("egl", "osmesa")


@dataclass(frozen=True)
class VideoOutcome:
    """What :func:`render_videos` did.

    Attributes:
        backend: the GL backend that rendered, or None when the videos were skipped.
        written: the files written.
        messages: one line per backend that failed, and the skip notice if any.
    """

    backend: str | None
    written: tuple[Path, ...]
    messages: tuple[str, ...]


def render_frames(
    arm_model: object,
    time_s: NDArray[np.float64],
    q_rad: NDArray[np.float64],
    *,
    fps: int = FPS,
    width: int = WIDTH,
    height: int = HEIGHT,
) -> Iterator[NDArray[np.uint8]]:
    """Render the replay at ``fps`` from the top camera, shape (height, width, 3) per frame.

    Needs a working GL context (MUJOCO_GL set before mujoco is imported).
    """
    import mujoco
    from PIL import Image, ImageDraw

    m = arm_model.model  # type: ignore[attr-defined]
    d = mujoco.MjData(m)
    renderer = mujoco.Renderer(m, height, width)
    tool = m.site("tool").id
    frame_times = np.arange(0.0, time_s[-1] + 1e-9, 1.0 / fps)
    trace: list[NDArray[np.float64]] = []
    identity = np.eye(3).ravel()
    colour = np.array([0.1, 0.3, 0.9, 1.0], dtype=np.float32)
    try:
        for k, t in enumerate(frame_times):
            d.qpos[:2] = [np.interp(t, time_s, q_rad[:, j]) for j in range(2)]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)  # the camera's pose is not part of mj_kinematics
            tip = d.site_xpos[tool].copy()
            # A zero-length connector has no orientation (NaN) and spoils the whole frame.
            if not trace or np.linalg.norm(tip - trace[-1]) > 1e-6:
                trace.append(tip)
            renderer.update_scene(d, camera="top")
            scene = renderer.scene
            for a, b in itertools.pairwise(trace):
                if scene.ngeom >= scene.maxgeom:
                    break
                geom = scene.geoms[scene.ngeom]
                mujoco.mjv_initGeom(
                    geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), identity, colour
                )
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.002, a, b)
                scene.ngeom += 1
            image = Image.fromarray(renderer.render())
            ImageDraw.Draw(image).text(
                (10, 10), f"t = {t:5.2f} s   frame {k + 1}/{len(frame_times)}", fill=(0, 0, 0)
            )
            yield np.asarray(image)
    finally:
        renderer.close()


def save_gif(path: Path, frames: Sequence[Any], *, fps: int = FPS) -> Path:
    """Write ``frames`` (PIL images) to ``path`` as a looping GIF at ``fps``, whole or not at all.

    Every frame is mapped, undithered, onto one palette taken from the last frame, which holds
    the whole tip trace: the scenes are a few flat colours, and one palette costs a small
    fraction of a palette per frame (Pillow's default).
    """
    from PIL import Image

    palette = frames[-1].convert("RGB").quantize(colors=256)
    indexed = [f.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    return write_atomic(
        path,
        lambda p: indexed[0].save(
            p, format="GIF", save_all=True, append_images=indexed[1:], duration=1000 // fps, loop=0
        ),
    )


def render_videos(
    npz_files: Sequence[Path], out_dir: Path, *, backends: Sequence[str] = BACKENDS
) -> VideoOutcome:
    """Render a GIF and a still frame per trajectory file, trying each GL backend in turn.

    Raises:
        RuntimeError: rendering failed for another reason than the GL backend.
    """
    messages: list[str] = []
    preferred = os.environ.get("MUJOCO_GL")
    order = [preferred, *[b for b in backends if b != preferred]] if preferred else list(backends)
    for k, backend in enumerate(order):
        env = {**os.environ, "MUJOCO_GL": backend}
        if backend in ("egl", "osmesa"):
            env["PYOPENGL_PLATFORM"] = backend
        proc = subprocess.run(
            [sys.executable, "-m", "harness.sim.video_child", str(out_dir), *map(str, npz_files)],
            env=env,
            capture_output=True,
            text=True,
            check=False,
            cwd=Path(__file__).resolve().parents[2],
        )
        if proc.returncode == 0:
            written = tuple(Path(line) for line in proc.stdout.split())
            return VideoOutcome(backend, written, tuple(messages))
        if proc.returncode != GL_FAILED:
            raise RuntimeError(f"rendering failed:\n{proc.stderr.strip()}")
        reason = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "no reason given"
        following = f"trying {order[k + 1].upper()}" if k + 1 < len(order) else "none left"
        messages.append(f"{backend.upper()} could not start ({reason}); {following}")
    messages.append("video skipped: no GL backend could start (tried " + ", ".join(order) + ")")
    return VideoOutcome(None, (), tuple(messages))

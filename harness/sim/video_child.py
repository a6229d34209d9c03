"""The rendering child of :func:`harness.sim.video.render_videos`: one GL backend, one process.

Run as ``python -m harness.sim.video_child OUT_DIR FILE...`` with ``MUJOCO_GL`` set; it exits
with :data:`~harness.sim.video.GL_FAILED` when that backend cannot start, so that the parent
can try the next one, and prints each file it wrote.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from harness.core.atomic import output_path, write_atomic
from harness.sim.video import FPS, GL_FAILED, render_frames, save_gif


def _render_one(npz: Path, out_dir: Path) -> list[Path]:
    from PIL import Image

    # MuJoCo is imported only after _child has checked that the GL backend starts.
    from harness.sim.replay import load_replay_inputs

    trajectory, _, arm_model = load_replay_inputs(npz)
    frames = [
        Image.fromarray(f) for f in render_frames(arm_model, trajectory.time_s, trajectory.q_rad)
    ]
    gif = output_path(out_dir, f"{npz.stem}.gif")
    still = output_path(out_dir, f"{npz.stem}_frame.png")
    save_gif(gif, frames, fps=FPS)
    write_atomic(still, lambda p: frames[-1].save(p, format="PNG"))
    return [gif, still]


def _child(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness.sim.video_child")
    parser.add_argument("out_dir")
    parser.add_argument("files", nargs="+")
    args = parser.parse_args(argv)
    backend = os.environ.get("MUJOCO_GL", "egl")
    try:
        import mujoco

        mujoco.GLContext(8, 8).make_current()
    except Exception as e:  # any failure to start GL means: try the next backend
        print(f"{backend}: {type(e).__name__}: {e}".splitlines()[0], file=sys.stderr)
        return GL_FAILED
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in args.files:
        for path in _render_one(Path(f), out_dir):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))

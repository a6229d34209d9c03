"""Offscreen video: a frame shows the arm where FK puts it; no GL: only the video is skipped.

Each test sets MUJOCO_GL itself: :func:`render_videos` tries the caller's MUJOCO_GL first, so
a test that inherited one would depend on the shell it was started from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from harness.core.kinematics import forward_kinematics
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import load_trajectory
from harness.sim.video import render_videos

# The top camera is orthographic, 0.8 m tall over 480 pixels, centred on (0, 0.25) m.
PX_PER_M = 480 / 0.8


def _pixel(x_cm: float, y_cm: float) -> tuple[int, int]:
    return round(320 + x_cm / 100 * PX_PER_M), round(240 - (y_cm / 100 - 0.25) * PX_PER_M)


def test_render_writes_a_video_and_a_frame_with_the_tip_where_fk_puts_it(
    tmp_path: Path, planned, monkeypatch
) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")  # Mesa renders EGL on the CPU; OSMesa comes next
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    trajectory = planned["case2_bezier"]
    outcome = render_videos([trajectory], tmp_path)
    assert outcome.backend is not None, outcome.messages
    with Image.open(tmp_path / "case2_bezier.gif") as gif:
        assert gif.n_frames > 60
    with Image.open(tmp_path / "case2_bezier_frame.png") as still:
        frame = np.asarray(still.convert("RGB")).astype(int)
    assert frame.shape == (480, 640, 3)
    assert frame.std() > 10, "the frame is blank"
    # The last frame shows the last pose: the (orange) arm at the elbow and along link 2 where
    # our forward kinematics puts them, the (blue) trace ending at the tip.
    traj = load_trajectory(trajectory)
    arm = load_scenario(traj.scenario_file).arm
    elbow, tip = forward_kinematics(arm, traj.q_rad[-1])
    for point in (elbow, (elbow + tip) / 2):
        col, row = _pixel(*point)
        patch = frame[row - 1 : row + 2, col - 1 : col + 2]
        assert (patch[..., 0] - patch[..., 2]).max() > 80, point  # orange: red >> blue
    col, row = _pixel(*tip)
    patch = frame[row - 2 : row + 3, col - 2 : col + 3]
    assert np.abs(patch[..., 0] - patch[..., 2]).max() > 60  # the floor is grey: R = B
    far = frame[470:475, 10:15]
    assert np.abs(far[..., 0] - far[..., 2]).max() < 10


@pytest.mark.parametrize("caller_gl", [None, "nonexistent"])
def test_without_a_gl_backend_only_the_video_is_skipped(
    tmp_path: Path, planned, monkeypatch, caller_gl: str | None
) -> None:
    # The caller's MUJOCO_GL is tried first (a shell with MUJOCO_GL=egl would render here), so
    # the test sets it: unset, or the same unusable backend.
    if caller_gl is None:
        monkeypatch.delenv("MUJOCO_GL", raising=False)
    else:
        monkeypatch.setenv("MUJOCO_GL", caller_gl)
    outcome = render_videos([planned["case2_bezier"]], tmp_path, backends=("nonexistent",))
    assert outcome.backend is None
    assert outcome.written == ()
    assert outcome.messages[-1].startswith("video skipped")
    assert "NONEXISTENT could not start" in outcome.messages[0]
    assert list(tmp_path.iterdir()) == []

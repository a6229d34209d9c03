"""The twin in pictures: the planned and executed tip traces in one figure, and a video of
the planned replay beside the executed one. Matplotlib, Pillow and the MuJoCo renderer are
imported only when a picture is drawn."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from harness.core.atomic import write_atomic
from harness.core.kinematics import forward_kinematics
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import Trajectory
from hw.twin.compare import TwinReport

__all__ = ["executed_trajectory", "write_picture", "write_video"]


def executed_trajectory(
    report: TwinReport, planned: Trajectory, *, dt_s: float = 1e-3
) -> Trajectory:
    """The executed motion as a trajectory on a uniform grid (each pose held until the next
    edge), with the planned trajectory's scenario, for the renderer."""
    end = max(float(report.motion.time_s[-1]), planned.duration_s)
    t = np.linspace(0.0, end, round(end / dt_s) + 1)
    q = report.motion.at(t)
    meta = {**planned.meta, "planner": f"{planned.meta.get('planner', '?')} (executed)"}
    arm = load_scenario(planned.scenario_file).arm if planned.scenario_file else None
    if arm is None:
        raise ValueError("the planned trajectory names no scenario file")
    _, tip = forward_kinematics(arm, q)
    return Trajectory(t, q, tip, meta, planned.scenario_file)


def write_picture(report: TwinReport, planned: Trajectory, scenario: Scenario, path: Path) -> Path:
    """Planned and executed tip traces in one picture, with the obstacles and, if the run
    was cut short, the pose where the arm stopped. Written through a temporary file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.sim.draw import draw_obstacles

    _, tip_exec = forward_kinematics(scenario.arm, report.motion.q_rad)
    fig, (ax, dev) = plt.subplots(1, 2, figsize=(11, 5), width_ratios=(1.2, 1))
    draw_obstacles(ax, scenario.obstacles)
    ax.plot(
        planned.xy_cm[:, 0], planned.xy_cm[:, 1], color="tab:blue", lw=3, alpha=0.5, label="planned"
    )
    ax.step(
        tip_exec[:, 0],
        tip_exec[:, 1],
        color="tab:red",
        lw=1,
        where="post",
        label="executed (pin log)",
    )
    elbow, tip = forward_kinematics(scenario.arm, report.stopped_q_rad[None, :])
    ax.plot(
        [0, elbow[0, 0], tip[0, 0]], [0, elbow[0, 1], tip[0, 1]], "k-o", ms=3, label="final pose"
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    state = "complete" if report.complete else "CUT SHORT"
    ax.set_title(
        f"{report.label}: {state}, max tip difference {report.max_tip_difference_cm * 10:.2f} mm"
    )
    ax.legend(loc="best", fontsize=8)
    # The difference is below a millimetre: its own panel, over time.
    t = report.motion.time_s
    _, tip_plan = forward_kinematics(
        scenario.arm,
        np.column_stack([np.interp(t, planned.time_s, planned.q_rad[:, j]) for j in (0, 1)]),
    )
    dev.step(t, 10 * np.linalg.norm(tip_plan - tip_exec, axis=1), where="post", lw=0.8)
    dev.set_xlabel("t [s]")
    dev.set_ylabel("planned - executed tip distance [mm]")
    dev.set_title("at each executed pose")
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=110))
    plt.close(fig)
    return path


def write_video(
    report: TwinReport, planned: Trajectory, planned_path: Path, out_dir: Path
) -> list[str]:
    """A GIF of the executed motion beside the planned one (left planned, right executed),
    each rendered by ``harness.sim.video`` offscreen (EGL, then OSMesa). Returns lines to print."""
    from PIL import Image, ImageDraw

    from harness.sim.video import FPS, render_videos, save_gif

    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="planar2r-twin-", dir=out_dir) as tmp:
        folder = Path(tmp)
        executed_path = executed_trajectory(report, planned).save(folder / "executed.npz")
        outcome = render_videos([planned_path, executed_path], folder)
        if outcome.backend is None:
            return list(outcome.messages)
        gifs = {p.stem: p for p in outcome.written if p.suffix == ".gif"}
        frames = []
        with Image.open(gifs[planned_path.stem]) as left, Image.open(gifs["executed"]) as right:
            n_left, n_right = getattr(left, "n_frames", 1), getattr(right, "n_frames", 1)
            for k in range(max(n_left, n_right)):
                left.seek(min(k, n_left - 1))
                right.seek(min(k, n_right - 1))
                pair = Image.new("RGB", (left.width + right.width, max(left.height, right.height)))
                pair.paste(left.convert("RGB"), (0, 0))
                pair.paste(right.convert("RGB"), (left.width, 0))
                draw = ImageDraw.Draw(pair)
                draw.text((10, 26), "planned", fill=(0, 0, 0))
                draw.text((left.width + 10, 26), "executed (firmware pulses)", fill=(0, 0, 0))
                frames.append(pair)
        target = out_dir / f"{planned_path.stem}_twin.gif"
        save_gif(target, frames, fps=FPS)
    return [*outcome.messages, f"wrote {target} (left planned, right executed; {outcome.backend})"]

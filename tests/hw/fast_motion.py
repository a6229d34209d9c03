"""Motions made too fast for the motors on purpose: a configuration whose speed and
acceleration limits are far above the motors' (so that only the torque check can refuse), and
a trajectory sped up by a factor."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from harness.core.trajectory import load_trajectory
from tests.conftest import ROOT

DEFAULT = (ROOT / "hw" / "steppers.toml").read_text()


def relaxed_config(folder: Path, *, safety_factor: float | None = None) -> Path:
    """The shipped configuration with speed and acceleration limits far above the motors',
    written to ``folder / "relaxed.toml"``."""
    text = DEFAULT
    for old, new in (
        ("max_velocity_rad_s = 1.5", "max_velocity_rad_s = 30.0"),
        ("max_velocity_rad_s = 2.0", "max_velocity_rad_s = 30.0"),
        ("max_acceleration_rad_s2 = 4.0", "max_acceleration_rad_s2 = 5000.0"),
        ("max_acceleration_rad_s2 = 6.0", "max_acceleration_rad_s2 = 5000.0"),
    ):
        assert old in text
        text = text.replace(old, new)
    if safety_factor is not None:
        text = text.replace("safety_factor = 1.5", f"safety_factor = {safety_factor}")
    path = folder / "relaxed.toml"
    path.write_text(text)
    return path


def sped_up(path: Path, factor: float, folder: Path | None = None) -> Path:
    """The trajectory in ``path`` run ``factor`` times as fast, written beside it (or in
    ``folder``)."""
    t = load_trajectory(path)
    faster = dataclasses.replace(
        t, time_s=t.time_s / factor, meta={**t.meta, "dt_s": t.meta["dt_s"] / factor}
    )
    out = (folder or path.parent) / f"{path.stem}_x{factor:g}.npz"
    return faster.save(out)

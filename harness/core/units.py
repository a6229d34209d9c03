"""The one factor between the paper's units and SI: the harness works in cm and radians, the
dynamics, the motors and MuJoCo in metres. Every conversion between them uses this."""

from __future__ import annotations

__all__ = ["CM_PER_M"]

#: Centimetres in a metre.
CM_PER_M = 100.0

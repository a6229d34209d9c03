"""Exceptions of the hardware side: one base class, one subclass per kind of failure."""

from __future__ import annotations

from harness.core.errors import HarnessError, InputFileError

__all__ = [
    "BoardResetError",
    "ConfigError",
    "HardwareError",
    "LimitError",
    "NoAnswerError",
    "PortError",
    "ProtocolError",
]


class HardwareError(HarnessError):
    """Base class of every error of the hardware path."""


class ConfigError(InputFileError, HardwareError):
    """The stepper configuration file is unreadable or a field is invalid."""


class LimitError(HardwareError):
    """The trajectory breaks a limit of the stepper configuration; names sample and joint."""


class PortError(HardwareError):
    """The serial port does not exist, is busy, or no board was found."""


class NoAnswerError(HardwareError):
    """The board does not answer, or answers with something that is not our protocol."""


class ProtocolError(HardwareError):
    """The board speaks another protocol version, or refused a command."""


class BoardResetError(HardwareError):
    """The board was reset during the run (its session is gone)."""

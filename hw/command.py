"""What hw's command lines share: the options that name the board, and how a failure ends
(one line on stderr and exit status 1, never a traceback)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from harness.core.errors import HarnessError
from hw.config import DEFAULT_CONFIG

__all__ = ["add_board_options", "run_command"]


def add_board_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config`` (the stepper configuration) and ``--port`` (the board's port)."""
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration TOML")
    parser.add_argument("--port", help="serial port (default: find the board)")


def run_command(body: Callable[[], int], *, interrupted: str | None = None, file: str = "?") -> int:
    """Run a command line's body; returns its exit status.

    An error of the harness or the hardware path, or a bad value, is printed as one line
    and gives 1; a file that cannot be read is named (``file`` when the error names none).
    Ctrl-C prints ``interrupted`` and gives 130; with None it is not caught.
    """
    try:
        return body()
    except (HarnessError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"error: {e.filename or file}: {e.strerror or e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if interrupted is None:
            raise
        print(interrupted, file=sys.stderr)
        return 130

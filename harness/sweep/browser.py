"""A real browser on the HTML report: Debian's headless Chromium, run as a command.

``chromium-headless-shell`` (the package of that name; ``make`` installs it) loads a page
from a file, runs its script, and either writes a screenshot or prints the document as the
script left it. Its log on stderr carries the page's console messages and uncaught errors.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["BROWSERS", "BrowserError", "PageLoad", "find_browser", "load_page"]

#: Command names tried in turn.
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
#: How long a page may take [s].
TIMEOUT_S = 120.0
WINDOW = (1280, 1000)


class BrowserError(RuntimeError):
    """No browser, or it failed to load the page."""


@dataclass(frozen=True)
class PageLoad:
    """What the browser said of one page.

    Attributes:
        dom: the document after its script ran (with ``dump_dom``), else "".
        console: the page's console messages and uncaught exceptions, one per line.
        log: the browser's whole log.
    """

    dom: str
    console: tuple[str, ...]
    log: str


def find_browser() -> str:
    """The path of a headless Chromium.

    Raises:
        BrowserError: none is installed (naming the Debian package).
    """
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    raise BrowserError(
        "no headless Chromium found (tried " + ", ".join(BROWSERS) + "); install Debian's "
        "chromium-headless-shell (make benchmark and make test do)"
    )


def _console_messages(log: str) -> tuple[str, ...]:
    """The page's console messages and uncaught exceptions, from Chromium's log. The log
    does not tell console.error from console.log (both are INFO:CONSOLE), so every message
    counts: the report's page prints none."""
    return tuple(
        line.strip() for line in log.splitlines() if ":CONSOLE" in line or "Uncaught" in line
    )


def load_page(
    page: Path, *, fragment: str = "", screenshot: Path | None = None, dump_dom: bool = False
) -> PageLoad:
    """Load ``page`` (a file) at ``#fragment`` in headless Chromium: write a PNG screenshot
    of the window to ``screenshot``, or return the document (``dump_dom``).

    Raises:
        BrowserError: no browser, or it failed or took longer than :data:`TIMEOUT_S`.
    """
    url = page.resolve().as_uri() + (f"#{fragment}" if fragment else "")
    with tempfile.TemporaryDirectory(prefix="planar2r-browser-") as profile:
        cmd = [
            find_browser(),
            "--headless",
            "--no-sandbox",  # root in a container has no user namespace to sandbox with
            "--disable-gpu",
            "--no-first-run",
            f"--user-data-dir={profile}",
            "--enable-logging=stderr",
            "--v=0",
            f"--window-size={WINDOW[0]},{WINDOW[1]}",
        ]
        # Chromium picks the format by the name's extension: it shoots into its own file.
        shot = Path(profile) / "screenshot.png"
        if screenshot is not None:
            cmd.append(f"--screenshot={shot}")
        if dump_dom:
            cmd.append("--dump-dom")
        env = {**os.environ, "HOME": profile}  # nothing of the user's profile is touched
        try:
            proc = subprocess.run(
                [*cmd, url], capture_output=True, text=True, timeout=TIMEOUT_S, env=env
            )
        except subprocess.TimeoutExpired:
            raise BrowserError(f"{page}: the browser took longer than {TIMEOUT_S:g} s") from None
        if proc.returncode != 0:
            tail = proc.stderr.strip().splitlines()[-1:] or ["no message"]
            raise BrowserError(f"{page}: the browser failed ({proc.returncode}): {tail[0]}")
        if screenshot is not None:
            if not shot.is_file():
                raise BrowserError(f"{page}: the browser wrote no screenshot")
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(shot, screenshot)
    return PageLoad(proc.stdout if dump_dom else "", _console_messages(proc.stderr), proc.stderr)

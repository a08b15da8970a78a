"""Opening an HTML file in headless Chromium: the DOM after load, and the console messages."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000"]
CONSOLE = re.compile(r":CONSOLE[:(]?\d*\)?\] (.*)")


@dataclass(frozen=True)
class Page:
    dom: str
    console: list[str]
    log: str


def chromium() -> str:
    """The Chromium binary; the test fails (does not skip) when it is missing."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    pytest.fail("headless Chromium is needed to check the HTML report: install the Debian package "
                "`chromium` (apt-get install chromium)")


def open_page(html: Path, profile: Path, width: int = 1280, height: int = 900) -> Page:
    """Load ``html`` in a ``width`` x ``height`` window; the DOM after its scripts ran, and the console."""
    proc = subprocess.run([chromium(), *FLAGS, f"--window-size={width},{height}", f"--user-data-dir={profile}",
                           "--dump-dom", html.resolve().as_uri()],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    console = [m.group(1) for m in CONSOLE.finditer(proc.stderr)]
    return Page(dom=proc.stdout, console=console, log=proc.stderr)

"""Where a results file comes from: the command that wrote it and the commit it ran on."""

from __future__ import annotations

import subprocess
from pathlib import Path


def _git(*args: str) -> str:
    root = Path(__file__).resolve().parents[3]
    done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
    if done.returncode:
        raise OSError(done.stderr.strip())
    return done.stdout.strip()


def commit() -> str:
    """The checked-out commit of the repository holding this package (``+dirty`` when the
    work tree differs from it), or ``unknown`` outside a git checkout."""
    try:
        head = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except OSError:  # no git, or not a checkout
        return "unknown"
    return head + ("+dirty" if dirty else "")


def header(command: str) -> list[str]:
    """Markdown lines naming the command that wrote a results file and the commit."""
    from halo_vrp import __version__

    return [f"Command: `{command}`", "", f"Commit: `{commit()}` (halo-vrp {__version__})"]

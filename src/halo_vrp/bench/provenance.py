"""Where a results file comes from: the command that wrote it and the commit it ran on."""

from __future__ import annotations

import subprocess
from pathlib import Path


def commit() -> str:
    """The checked-out commit of the repository holding this package (``+dirty`` when the
    work tree differs from it), or ``unknown`` outside a git checkout."""
    root = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def header(command: str) -> list[str]:
    """Markdown lines naming the command that wrote a results file and the commit."""
    from halo_vrp import __version__

    return [f"Command: `{command}`", "", f"Commit: `{commit()}` (halo-vrp {__version__})"]

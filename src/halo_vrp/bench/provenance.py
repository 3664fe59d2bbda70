"""Where a results file comes from: the command that wrote it and the commit it ran on.

The commit is read when this module is first imported, at the start of a bench, so that a
results file names the code that computed it even if the work tree moves on during a long run.
Results files themselves (under ``benchmarks/results``) do not make a tree dirty: a bench
rewrites its own.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[3]
_RESULTS = "benchmarks/results"


def _git(*args: str) -> str:
    done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True, text=True)
    if done.returncode:
        raise OSError(done.stderr.strip())
    return done.stdout.strip()


def commit() -> str:
    """The checked-out commit of the repository holding this package (``+dirty`` when a
    tracked file outside ``benchmarks/results`` differs from it), or ``unknown`` outside a git
    checkout."""
    try:
        head = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no", "--", ".", f":!{_RESULTS}")
    except OSError:  # no git, or not a checkout
        return "unknown"
    return head + ("+dirty" if dirty else "")


STARTED = commit()  # the code a bench that imports this runs


def relative_command(command: str) -> str:
    """``command`` with every absolute path that exists written relative to the working
    directory, so that a results file names no machine's folders."""
    words = shlex.split(command)
    for k, word in enumerate(words):
        if os.path.isabs(word) and os.path.exists(word):
            words[k] = os.path.relpath(word)
    return shlex.join(words)


def header(command: str) -> list[str]:
    """Markdown lines naming the command that wrote a results file and the commit it ran on
    (and the commit at the end, when the tree moved on during the run)."""
    from halo_vrp import __version__

    line = f"Commit: `{STARTED}` (halo-vrp {__version__})"
    now = commit()
    if now != STARTED:
        line += f"; the tree was at `{now}` when the run ended"
    return [f"Command: `{relative_command(command)}`", "", line]

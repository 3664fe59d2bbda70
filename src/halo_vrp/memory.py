"""What a solve or a mission will take, against what the machine has: a request beyond memory
is one error line with the estimate, not a process the kernel kills."""

from __future__ import annotations

import os

from halo_vrp.errors import HaloError


def available_bytes() -> int:
    """Memory this process may still take, in bytes (Linux ``MemAvailable``, else free pages)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def require(need: int, what: str) -> None:
    """Raise ``HaloError`` when ``what`` needs more than ``available_bytes``."""
    have = available_bytes()
    if need > have:
        raise HaloError(
            f"{what} needs about {need / 2**30:.1f} GiB; {have / 2**30:.1f} GiB is available"
        )

"""Zenoh sessions on loopback, and a subscriber whose samples wait in a queue."""

from __future__ import annotations

import queue

from halo_vrp.errors import HaloError


def _zenoh():
    try:
        import zenoh
    except ImportError:  # an optional extra: only the processes of a mission need it
        raise HaloError("running on robots needs: pip install 'halo-vrp[onboard]'") from None
    return zenoh


CONNECT_TIMEOUT_S = 30.0


def open_session(endpoint: str, *, mode: str = "client", listen: bool = False):
    """A Zenoh session that connects to ``endpoint`` (trying for ``CONNECT_TIMEOUT_S``) or,
    with ``listen``, listens there; multicast scouting off, so that only the named endpoint is
    reached."""
    zenoh = _zenoh()
    config = zenoh.Config()
    config.insert_json5("mode", f'"{mode}"')
    config.insert_json5("scouting/multicast/enabled", "false")
    # Zenoh's default puts messages over 3 KiB through a 16 MiB shared-memory pool in each
    # process, and maps every peer's pool it hears from: a fifth of a robot process's memory,
    # for a speed-up only processes on one machine could have
    config.insert_json5("transport/shared_memory/enabled", "false")
    config.insert_json5("listen/endpoints" if listen else "connect/endpoints", f'["{endpoint}"]')
    if not listen:  # processes start in any order: wait for the router a while
        config.insert_json5("connect/timeout_ms", str(int(1e3 * CONNECT_TIMEOUT_S)))
    try:
        return zenoh.open(config)
    except Exception as err:  # zenoh raises its own error type for an unreachable endpoint
        raise HaloError(f"cannot open a Zenoh session at {endpoint}: {err}") from None


def publisher(session, key_expr: str):
    """A publisher that blocks rather than drops when the network is congested: Zenoh's
    default drops, and a lock-step mission of 100 robots lost inboxes that way (whole robot
    processes then waited for a message that never came)."""
    zenoh = _zenoh()
    return session.declare_publisher(
        key_expr,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )


class Inbox:
    """The samples of some key expressions, ``(key, payload)`` in arrival order."""

    def __init__(self, session, key_exprs: str | list[str]) -> None:
        self._queue: queue.Queue = queue.Queue()
        put = self._queue.put
        keys = [key_exprs] if isinstance(key_exprs, str) else key_exprs
        self._subs = [
            session.declare_subscriber(k, lambda s: put((str(s.key_expr), s.payload.to_bytes())))
            for k in keys
        ]

    def get(self, timeout: float | None) -> tuple[str, bytes] | None:
        """The next sample, or ``None`` after ``timeout`` seconds."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

"""``SolveOptions``: every knob of an offline solve, in one place.

The command line's solve options are made from these fields (name, default and help), a TOML
file holds them by the same names (``SolveOptions.from_toml``), and the benchmark's method
rows are options too; each method reads only its own fields.
"""

from __future__ import annotations

import numbers
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from halo_vrp.errors import HaloError


def _knob(default, kind: type, help: str, metavar: str | None = None, least=None):
    """A field with its type, its least value (``None``: any) and its command-line help."""
    meta = {"kind": kind, "least": least, "help": help, "metavar": metavar}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class SolveOptions:
    """How a solve runs; each method reads only its own fields.

    Parameters
    ----------
    time_limit
        Seconds of wall time: ``anytime``'s whole solve, start included, and OR-Tools' and
        LKH's search. The constructions (``halo``, ``sweep``) ignore it.
    iterations
        ``anytime``: ruin-and-recreate steps of the polish instead of the clock, so that the
        solution depends on the seed alone; ``None``: until ``time_limit``.
    seed
        Seeds every random choice; same seed, same solution.
    turns
        ``halo``: anchor turns decoded, the best routed allocation kept; ``None``: the
        decoder's default (``halo_vrp.allocator.decode.default_turns``), 1: greedy.
    samples
        ``halo``: allocations sampled from each turn's ``P`` besides its argmax (0: none).
    model
        ``halo``: a shipped network's name (``default``, ``paper``, ``online``) or a model file.
    load_rounds
        ``halo``: rounds of load feedback before decoding; ``None``: the decoder's default
        (``halo_vrp.allocator.decode.LOAD_ROUNDS``), 0: the network alone.
    threads
        numba and torch threads; ``None``: one below ``halo_vrp.threads.SERIAL_BELOW_TASKS``
        tasks, else every core. The solution does not depend on it.
    """

    time_limit: float = _knob(
        1.0, float, "seconds: anytime's whole solve, OR-Tools' and LKH's search", "S", least=0.0
    )
    iterations: int | None = _knob(
        None, int, "anytime: K polish steps instead of the clock (the same seed, the same routes)",
        "K", least=0,
    )  # fmt: skip
    seed: int = _knob(0, int, "seeds every random choice")
    turns: int | None = _knob(
        None, int, "halo: anchor turns decoded, the best kept (default 4, 1 above 20 robots)",
        "T", least=1,
    )  # fmt: skip
    samples: int = _knob(
        0, int, "halo: allocations sampled from each turn besides its argmax", "K", least=0
    )
    model: str = _knob("default", str, "halo: default, paper, online or a model file (.pt)")
    load_rounds: int | None = _knob(
        None, int, "halo: rounds of load feedback (default 60; 0: the network alone)", "R", least=0
    )
    threads: int | None = _knob(
        None, int, "numba and torch threads (default: 1 below 200 tasks, else every core)", "N",
        least=1,
    )  # fmt: skip

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            check(f, value)
            if f.metadata["kind"] is int and value is not None:
                object.__setattr__(self, f.name, int(value))  # 3.0 from a file is 3

    @classmethod
    def from_toml(cls, path: str | Path) -> SolveOptions:
        """Options from a TOML file of ``name = value`` lines, by the fields' names."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, UnicodeDecodeError) as exc:
            raise HaloError(f"{path}: cannot read the options ({type(exc).__name__})") from None
        except tomllib.TOMLDecodeError as exc:
            raise HaloError(f"{path}: not TOML ({exc})") from None
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise HaloError(
                f"{path}: unknown solve options {unknown}; the options are {sorted(known)}"
            )
        try:
            return cls(**data)
        except HaloError as exc:
            raise HaloError(f"{path}: {exc}") from None


def check(f, value) -> None:
    """Raise ``HaloError`` unless ``value`` suits the option field ``f``: its kind (an integer
    count, a finite number, a non-empty name), at least its least value (above it for a float:
    a time limit is positive), or ``None`` where that is the default."""
    kind, least = f.metadata["kind"], f.metadata["least"]
    name = f.name.replace("_", " ")
    if value is None and f.default is None:
        return
    if kind is str:
        if not isinstance(value, str) or not value:
            raise HaloError(f"{name} must be a name, got {value!r}")
        return
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not number or not np.isfinite(value) or (kind is int and not float(value).is_integer()):
        what = "an integer" if kind is int else "a finite number"
        raise HaloError(f"{name} must be {what}, got {value!r}")
    if least is not None and (value <= least if kind is float else value < least):
        rule = f"above {least:g}" if kind is float else f"at least {least}"
        raise HaloError(f"{name} must be {rule}, got {value}")

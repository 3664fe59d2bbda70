"""The command line's argument types and the option groups several commands share.

Each type turns one argument's text into its value or into argparse's one-line error.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def default_benchmarks() -> Path:
    """``../shared/benchmarks`` beside the working directory or beside the repository."""
    for root in (Path.cwd().parent, Path(__file__).resolve().parents[4]):
        if (root / "shared" / "benchmarks").is_dir():
            return root / "shared" / "benchmarks"
    return Path("../shared/benchmarks")


def output_dir(path: str | Path) -> Path:
    """The folder ``path``, made if it is not there; one ``HaloError`` line if it cannot be."""
    from halo_vrp.errors import HaloError

    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise HaloError(f"{out}: a file, not a folder for the results") from None
    except OSError as exc:
        raise HaloError(f"{out}: cannot make the folder ({exc.strerror})") from None
    return out


def int_at_least(minimum: int):
    """An argparse type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    return parse


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def nonneg_float(text: str) -> float:
    """An argparse type: a number ``>= 0``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a positive finite number."""
    value = nonneg_float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def unit_float(text: str) -> float:
    """An argparse type: a share in ``[0, 1)``."""
    value = nonneg_float(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1), got {text}")
    return value


def speeds(text: str) -> list[float]:
    """An argparse type: comma-separated positive speeds."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    if not all(v > 0 and v < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"speeds must be positive and finite, got {text}")
    return values


def robot_ids(text: str) -> list[int]:
    """``--ids``: ``I`` or ``A-B`` (inclusive)."""
    first, _, last = text.partition("-")
    try:
        a, b = int(first), int(last or first)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes I or A-B, got {text!r}") from None
    if a < 0 or b < a:
        raise argparse.ArgumentTypeError(f"takes I or A-B with 0 <= A <= B, got {text!r}")
    return list(range(a, b + 1))


def field_flags(p: argparse.ArgumentParser, config: type, suppress: bool = False) -> None:
    """A flag for each field of the dataclass ``config`` that has help in its metadata, with
    that help, its kind and its default. The class validates the values (one ``HaloError``
    line); ``suppress``: a flag not given is absent from the namespace, its field left to a
    file or to the class's default."""
    from dataclasses import fields

    for f in fields(config):
        if "help" not in f.metadata:
            continue
        kind = f.metadata["kind"]
        shown = "" if f.default is None else f" (default: {f.default})"
        p.add_argument(
            "--" + f.name.replace("_", "-"),
            type=_typed(kind),
            default=argparse.SUPPRESS if suppress else f.default,
            metavar=f.metadata.get("metavar") or kind.__name__.upper(),
            help=f.metadata["help"] + shown,
        )


def _typed(kind: type):
    """An argparse type: text to ``kind`` (a number or a name), or argparse's error."""

    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {kind.__name__}: {text!r}") from None

    return parse


def instance_options(p: argparse.ArgumentParser) -> None:
    """How instance files are read, the same for solve and check."""
    p.add_argument("--robots", type=positive_int, help="fleet size (overrides VEHICLES)")
    p.add_argument(
        "--speeds",
        type=speeds,
        metavar="V[,V...]",
        help="robot speeds, one for all or one per robot (default: the file's, else 1)",
    )
    p.add_argument(
        "--tsplib-rounding",
        action="store_true",
        help="EUC_2D costs rounded to integers as TSPLIB defines them (default: float)",
    )


def engine_options(b: argparse.ArgumentParser, partial: str) -> None:
    """``--engine``, ``--address`` and ``--resume``, the same for both benches."""
    b.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local: worker processes on this machine; ray: one Ray task per run (needs the "
        "cluster extra)",
    )
    b.add_argument(
        "--address",
        help="--engine ray: the cluster's HOST:PORT (from ray start --head) or auto "
        "(default: RAY_ADDRESS, else a private Ray instance on this machine)",
    )
    b.add_argument(
        "--resume", action="store_true", help=f"continue a killed bench from its {partial}"
    )

"""Benchmark suites: named sets of instances with the published reference values beside them.

Generated suites need no data; the shared sets are read from ``data_dir`` (the folder
``../shared/benchmarks``), never copied into the repository.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from halo_vrp import io
from halo_vrp.errors import HaloError
from halo_vrp.generate import generate
from halo_vrp.instance import Instance


@dataclass
class Setting:
    """One row group of a suite: instances that share a size and fleet, and their references."""

    label: str
    instances: list[Instance]
    references: dict[str, float] = field(default_factory=dict)


# GaS paper, Table 1, on the seed-3333 set (as the set's README gives them): (n incl. depot, m).
SEED3333_REFERENCES = {
    (50, 2): {"LKH3 600s": 3.1517, "GaS x128": 3.1918},
    (50, 3): {"LKH3 600s": 2.4338, "GaS x128": 2.4598},
    (50, 5): {"LKH3 600s": 2.0234, "GaS x128": 2.0301},
    (50, 10): {"LKH3 600s": 1.9317, "GaS x128": 1.9305},
    (100, 2): {"LKH3 600s": 4.0694, "GaS x128": 4.1852},
    (100, 3): {"LKH3 600s": 2.9436, "GaS x128": 3.0157},
    (100, 5): {"LKH3 600s": 2.2058, "GaS x128": 2.2285},
    (100, 10): {"LKH3 600s": 1.9640, "GaS x128": 1.9524},
}
# Seed paper, Table I (HALO's own row), centre depot, 10 robots.
PAPER_REFERENCES = {50: 1.65, 100: 1.92, 600: 3.62, 800: 4.08, 1000: 4.57}
# Best known min-max values (as the mTSPLib set's README gives them).
MTSPLIB_BEST = {
    "eil51": {2: 222.73, 3: 159.57, 5: 118.13, 7: 112.07},
    "berlin52": {2: 4110.21, 3: 3149.82, 5: 2440.92, 7: 2440.92},
    "eil76": {2: 280.85, 3: 195.72, 5: 143.4, 7: 127.56},
    "rat99": {2: 665.99, 3: 518.58, 5: 453.85, 7: 437.66},
}
MINMAX_BEST = {
    "mtsp51": {3: 159.57, 5: 118.13, 10: 112.07},
    "mtsp100": {3: 8509.16, 5: 6765.73, 10: 6358.49, 20: 6358.49},
    "mtsp150": {3: 13131.64, 5: 8466, 10: 5557, 20: 5246.49, 30: 5246.49},
    "gtsp150": {3: 2407.59, 5: 1741.61, 10: 1554.64, 20: 1554.64, 30: 1554.64},
    "kroa200": {3: 10740.82, 5: 7415.54, 10: 6223.22, 20: 6223.22},
    "lin318": {3: 15963.82, 5: 11458.20, 10: 9731.17, 20: 9731.17},
    "rat783": {3: 3198.28, 5: 2066.38, 10: 1358.06, 20: 1231.69},
    "pcb1173": {3: 20983.55, 5: 13402.30, 10: 8120.45, 20: 6528.86},
}


def _need(path: Path) -> Path:
    if not path.exists():
        raise HaloError(f"{path}: benchmark data not found (give its folder with --data)")
    return path


def _seed(seed: int, i: int) -> int:
    return seed * 100_003 + i


def paper_suite(data_dir: Path, count: int | None, seed: int) -> list[Setting]:
    """The seed paper's protocol: centre depot, 10 robots, uniform tasks, seeded."""
    count = count or 20
    return [
        Setting(
            f"n={n} m=10",
            [generate(n, 10, seed=_seed(seed, i), name=f"paper_n{n}_{i}") for i in range(count)],
            {"paper HALO": PAPER_REFERENCES[n]},
        )
        for n in (50, 100, 600, 800, 1000)
    ]


def generalisation_suite(data_dir: Path, count: int | None, seed: int) -> list[Setting]:
    """Sizes and depots the model was not trained on: big fleets, random and many depots."""
    count = count or 10
    cases = [
        (1000, 50, "centre"),
        (1000, 100, "centre"),
        (100, 10, "uniform"),
        (1000, 10, "uniform"),
        (100, 10, "per-robot"),
        (1000, 10, "per-robot"),
        (1000, 50, "per-robot"),
    ]
    return [
        Setting(
            f"n={n} m={m} depot={depot}",
            [
                generate(n, m, seed=_seed(seed, i), depot=depot, name=f"gen_n{n}_m{m}_{depot}_{i}")
                for i in range(count)
            ],
        )
        for n, m, depot in cases
    ]


def seed3333_suite(data_dir: Path, count: int | None, seed: int) -> list[Setting]:
    """The shared seed-3333 set (random depot), m in {2, 3, 5, 10}, n in {50, 100}."""
    settings = []
    for n in (50, 100):
        path = _need(data_dir / "eqt_seed3333" / f"mtsp{n}.npz")
        for m in (2, 3, 5, 10):
            instances = io.read_npz(path, m)[:count]
            settings.append(Setting(f"n={n} m={m}", instances, SEED3333_REFERENCES[(n, m)]))
    return settings


def _tsplib_suite(folder: Path, best: dict[str, dict[int, float]]) -> list[Setting]:
    settings = []
    for name, per_m in best.items():
        base = io.read_vrplib(_need(folder / f"{name}.tsp"), 1)
        for m, value in per_m.items():
            settings.append(Setting(f"{name} m={m}", [base.with_robots(m)], {"best known": value}))
    return settings


def mtsplib_suite(data_dir: Path, count: int | None, seed: int) -> list[Setting]:
    """mTSPLib (min-max), m in {2, 3, 5, 7}."""
    return _tsplib_suite(data_dir / "mtsplib", MTSPLIB_BEST)


def minmax_suite(data_dir: Path, count: int | None, seed: int) -> list[Setting]:
    """The larger min-max sets of HSNR/HGA (up to 1173 nodes)."""
    return _tsplib_suite(data_dir / "minmax_sets", MINMAX_BEST)


SUITES: dict[str, Callable[[Path, int | None, int], list[Setting]]] = {
    "paper": paper_suite,
    "generalisation": generalisation_suite,
    "seed3333": seed3333_suite,
    "mtsplib": mtsplib_suite,
    "minmax": minmax_suite,
}

"""A bench's rows as they finish: the progress bar, the ``*.partial.csv`` and ``--resume``.

A bench appends every row to its partial file the moment the row comes back from its engine
(``halo_vrp.bench.engine``), so a killed bench loses only the runs in flight; resumed with
the same options it runs only what the file lacks. The file goes once the results are written.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Hashable, Sequence
from pathlib import Path

from tqdm import tqdm

from halo_vrp.bench.engine import Engine
from halo_vrp.errors import HaloError


def parse_cell(value: str | None, text: bool = False):
    """A cell of a partial file back as the bench wrote it (``csv`` writes ``None`` as an
    empty cell and numbers by ``repr``, so they come back exactly); ``None``: a cell missing
    from a row cut short. ``text``: the column holds strings (kept as written)."""
    if value is None:
        return None
    if text:
        return value
    if value == "":
        return None
    if value in ("True", "False"):
        return value == "True"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def read_partial(path: str | Path, text: Sequence[str] = ()) -> list[dict]:
    """The rows of a killed bench's partial file, typed as the bench made them.

    Each row is flushed whole with its line end, so only the last line can have been cut
    short by the kill: without its line end it is dropped. ``text``: the columns that hold
    strings (kept as written, the empty string included).
    """
    with Path(path).open(newline="") as f:
        lines = f.read().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
    # a row with cells beyond the header keeps them under the key None, one with fewer has
    # None values: neither is ours
    return [
        {k: parse_cell(v, k in text) for k, v in row.items()}
        for row in csv.DictReader(lines)
        if None not in row and None not in row.values()
    ]


def resumable(
    path: Path,
    resume: bool,
    key: Callable[[dict], Hashable],
    planned: set,
    text: Sequence[str] = (),
) -> list[dict]:
    """The rows of ``path`` that belong to this bench (``key(row)`` in ``planned``), to keep.

    Without ``resume`` an existing partial file is an error rather than lost work.
    """
    if not path.exists():
        return []
    if not resume:
        raise HaloError(
            f"{path} holds the runs of an unfinished bench: pass --resume to continue it "
            "(same options), or delete it to start over"
        )
    rows, seen = [], set()
    for row in read_partial(path, text):
        k = key(row)
        if k in planned and k not in seen:
            rows.append(row)
            seen.add(k)
    return rows


def collect(
    engine: Engine,
    fn: Callable,
    todo: Sequence,
    path: Path,
    done: list[dict],
    key: Callable[[dict], Hashable],
    desc: str,
    progress: bool = True,
    label: Callable[[dict], str] | None = None,
) -> list[dict]:
    """``done`` and ``fn`` of every item of ``todo`` (run by ``engine``), each new row
    appended to ``path`` and counted on a tqdm bar as it arrives; returns the rows.

    ``key``: a row's run (a row already there is not taken twice); ``label``: the bar's note
    for a row.
    """
    if done:  # rewritten with the rows kept (a row cut short by the kill is gone), then appended
        spare = path.with_suffix(".tmp")
        with spare.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(done[0]))
            writer.writeheader()
            writer.writerows(done)
        os.replace(spare, path)
    rows = list(done)
    seen = {key(r) for r in done}
    bar = tqdm(
        total=len(done) + len(todo), initial=len(done), desc=desc, unit="run", disable=not progress
    )
    with path.open("a" if done else "w", newline="") as log:
        writer = None
        for row in engine.map_unordered(fn, todo):
            if key(row) in seen:
                continue
            seen.add(key(row))
            rows.append(row)
            if writer is None:
                writer = csv.DictWriter(log, fieldnames=list(row))
                if not done:
                    writer.writeheader()
            writer.writerow(row)
            log.flush()
            bar.update()
            if label is not None:
                bar.set_postfix_str(label(row))
    bar.close()
    return rows

"""The shipped networks as ONNX graphs run by ONNX Runtime: the offline decode without torch.

Importing torch takes about 1.7 s on a quiet 2-core machine, some fifty times a 100-task decode;
ONNX Runtime imports in 0.05 s and opens a shipped network in 0.08 s, so a command-line ``halo
solve`` runs its network here. ``export`` writes ``weights/<name>.onnx`` from ``weights/<name>.pt``:
the graph builder and the network's scores as one graph (what ``halo_vrp.allocator.traced`` traces),
with the source's SHA-256 in its metadata so that a stale export fails the tests. Scores agree with
torch's to about 1e-4.

The graph holds for any robot count and turn count and for ``min_tasks`` tasks or more; below,
the graph builder's ``min(knn, n - 1)`` edges per task take another branch, and those small
instances run the torch network (``halo_vrp.solve``). Writing an export needs torch, ``onnx``
and ``onnxscript`` (the ``export`` extra, part of ``dev``):
``python -m halo_vrp.allocator.exported [NAME ...]``.
"""

from __future__ import annotations

import hashlib
import sys
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from halo_vrp.errors import HaloError

INPUTS = ("starts", "ends", "tasks", "shift")


@dataclass(frozen=True)
class ExportedNetwork:
    """One shipped network opened in ONNX Runtime.

    Attributes
    ----------
    runner
        The ``onnxruntime.InferenceSession`` (one intra-op thread: a 100-task decode's scores
        take about 2 ms, and the result does not depend on the machine's cores).
    min_tasks
        The fewest tasks the graph holds for.
    symmetry
        The network's symmetry breaker (``"none"``: no anchors to turn).
    source_sha256
        SHA-256 of the ``.pt`` file it was exported from.
    """

    runner: object
    min_tasks: int
    symmetry: str
    source_sha256: str

    def scores(self, starts, ends, tasks, shift) -> np.ndarray:
        """Scores ``u`` (T, N, M) of one instance under the anchor turns ``shift`` (T,):
        ``starts`` / ``ends`` (1, M, 2) and ``tasks`` (1, N, 2), in instance units."""
        feed = {
            name: np.ascontiguousarray(a, np.float32)
            for name, a in zip(INPUTS, (starts, ends, tasks, shift), strict=True)
        }
        return self.runner.run(None, feed)[0]


def _weights(name: str, suffix: str) -> Path | None:
    ref = resources.files("halo_vrp.allocator") / "weights" / f"{name}{suffix}"
    path = Path(str(ref))
    return path if path.is_file() else None


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@cache
def exported_network(name: str) -> ExportedNetwork | None:
    """The shipped network ``name`` in ONNX Runtime, opened once per process; ``None`` for a
    name with no shipped export (a checkpoint path)."""
    path = _weights(name, ".onnx") if name.isidentifier() else None  # a name, not a path
    if path is None:
        return None
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.log_severity_level = 3  # its warnings are about graph rewrites, not results
    runner = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    meta = runner.get_modelmeta().custom_metadata_map
    return ExportedNetwork(runner, int(meta["min_tasks"]), meta["symmetry"], meta["source_sha256"])


def export(name: str, out: Path | None = None) -> Path:
    """Export the shipped network ``name`` to ``out`` (default ``weights/<name>.onnx``)."""
    import onnx
    import torch
    from onnxscript import opset18 as op

    from halo_vrp.allocator.graph import build_graph
    from halo_vrp.allocator.model import load_network

    source = _weights(name, ".pt")
    if source is None:
        raise HaloError(f"no shipped weights named {name!r}")
    out = source.with_suffix(".onnx") if out is None else Path(out)
    model = load_network(name)
    model.eval()
    knn = model.config.knn
    min_tasks = knn + 1  # the builder's knn edges per task (the spacing's 2 fit below it)

    class Scores(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, starts, ends, tasks, shift):
            return self.net.scores(build_graph(starts, ends, tasks, k=knn), shift)

    # ONNX has no stable sort and no searchsorted. The anchors' sort keys are made distinct
    # (a rank offset of 1e-7), so TopK's order is the stable one; searchsorted (left) of q in
    # a sorted row is the count of entries below q.
    def sort_stable(x, stable=None, dim=-1, descending=False):
        k = op.Gather(op.Shape(x), op.Constant(value_ints=[dim]))
        return op.TopK(x, k, axis=dim, largest=1 if descending else 0, sorted=1)

    def searchsorted(seq, q, out_int32=False, right=False, side=None, sorter=None):
        below = op.Less(
            op.Unsqueeze(seq, op.Constant(value_ints=[1])),
            op.Unsqueeze(q, op.Constant(value_ints=[2])),
        )
        return op.ReduceSum(op.Cast(below, to=7), op.Constant(value_ints=[2]), keepdims=0)

    rng = np.random.default_rng(0)
    example = tuple(
        torch.from_numpy(rng.random(shape).astype(np.float32))
        for shape in ((1, 5, 2), (1, 5, 2), (1, 100, 2), (4,))
    )
    robots = torch.export.Dim("robots", min=1)
    turns = torch.export.Dim("turns", min=1)
    dims = ({1: robots}, {1: robots}, {1: torch.export.Dim("tasks", min=min_tasks)}, {0: turns})
    with torch.inference_mode():
        program = torch.onnx.export(
            Scores().eval(),
            example,
            dynamo=True,
            input_names=list(INPUTS),
            output_names=["u"],
            dynamic_shapes=dims,
            custom_translation_table={
                torch.ops.aten.sort.stable: sort_stable,
                torch.ops.aten.searchsorted.Tensor: searchsorted,
            },
            verbose=False,
        )
    proto = program.model_proto
    meta = {
        "min_tasks": str(min_tasks),
        "symmetry": model.config.symmetry,
        "source_sha256": sha256(source),
    }
    for key, value in meta.items():
        proto.metadata_props.add(key=key, value=value)
    onnx.save_model(proto, str(out), save_as_external_data=False)
    return out


def main(argv: list[str] | None = None) -> int:
    from halo_vrp.allocator.model import SHIPPED

    for name in (argv if argv is not None else sys.argv[1:]) or SHIPPED:
        print(f"wrote {export(name)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

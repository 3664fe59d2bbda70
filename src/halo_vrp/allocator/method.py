"""The ``halo`` offline method: the network allocates, the router routes each robot's share.

A command-line solve runs the shipped networks' ONNX exports (``halo_vrp.allocator.exported``),
so that it does not import torch; only a model file, or an instance smaller than the export
holds, loads the torch network.
"""

from __future__ import annotations

from halo_vrp.allocator.decode import LOAD_ROUNDS, decode, decode_name
from halo_vrp.instance import Instance
from halo_vrp.options import SolveOptions
from halo_vrp.solution import Solution


def exported_for(num_tasks: int, model: str):
    """The ONNX export that runs ``model`` on ``num_tasks`` tasks without torch, or ``None``
    (a model file, or fewer tasks than the export holds)."""
    from halo_vrp.allocator.exported import exported_network

    net = exported_network(model)
    return net if net is not None and num_tasks >= net.min_tasks else None


def solve_halo(instance: Instance, options: SolveOptions) -> tuple[Solution, str]:
    """The ``halo`` method: the network allocates (its ONNX export where one holds, else the
    torch network: a model file, or fewer tasks than the export holds), the router routes each
    robot's share; the solution and its name (``decode_name``)."""
    rounds = LOAD_ROUNDS if options.load_rounds is None else options.load_rounds
    kw = dict(turns=options.turns, samples=options.samples, load_rounds=rounds)
    net = exported_for(instance.num_tasks, options.model)
    if net is not None:
        anchored = net.symmetry != "none"
        solution = decode(instance, net.scores, anchored=anchored, seed=options.seed, **kw)
    else:  # a model file, or fewer tasks than the export holds: the torch network
        from halo_vrp.allocator.model import load_network
        from halo_vrp.allocator.policy import allocate

        network = load_network(options.model)
        anchored = network.config.symmetry != "none"
        solution = allocate(network, instance, seed=options.seed, **kw)
    return solution, decode_name(instance.num_robots, options.turns, options.samples, anchored)

"""Copies of a running mission's state, to run on from the same moment twice."""

from __future__ import annotations

import copy

import numpy as np


def fork(obj):
    """An independent copy of ``obj``: arrays, lists (one level down) and dicts copied, parts
    with a ``fork`` method forked, random generators copied with their state; everything else
    (numbers, tuples, the scenario, the policy) shared."""
    other = copy.copy(obj)
    for name, value in vars(obj).items():
        if isinstance(value, np.ndarray):
            value = value.copy()
        elif isinstance(value, list):
            # plans, heard and tracks hold lists, memory dicts; the rest numbers or tuples
            nested = bool(value) and isinstance(value[0], list | dict)
            value = [v.copy() for v in value] if nested else value.copy()
        elif isinstance(value, dict):
            value = dict(value)
        elif isinstance(value, np.random.Generator):
            bits = type(value.bit_generator)()
            bits.state = value.bit_generator.state
            value = np.random.Generator(bits)
        elif hasattr(value, "fork"):
            value = value.fork()
        setattr(other, name, value)
    return other

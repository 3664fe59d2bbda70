"""The HALO allocator: the heterogeneous graph network that gives tasks to robots.

- ``graph``: the robot-task graph of an instance (``build_graph``); ``layers``: its dense
  graph layers; ``anchors``: the robots' angular anchors, the network's symmetry breaker;
- ``model``: the network (``HaloNet``, ``ModelConfig``), its checkpoints and the one loader
  of shipped weights and model files (``load_network``);
- ``load_rounds``: load feedback on hard allocations; ``decode``: from the network's scores to
  a routed ``Solution`` (numpy, no torch); ``method``: the offline ``halo`` method;
  ``policy``: ``log P`` for training and the online policies, and the decode of a torch
  network;
- ``exported`` and ``traced``: the shipped networks as ONNX graphs (the offline decode without
  torch) and as traced torch graphs (the online group splits).

Nothing is imported here: the torch modules load only where a network runs.
"""

"""The array core on torch tensors (``state``, ``dynamics``, ``observation``: the numpy core's passes on one
device; ``vector``: its batched face, ``TorchFleetVectorEnv``), for sampling on a GPU. Needs torch; the numpy
core stays the default and never imports it."""

from .vector import TorchFleetVectorEnv

__all__ = ["TorchFleetVectorEnv"]

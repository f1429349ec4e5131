"""The array core on torch tensors (``state``, ``dynamics``, ``observation``: the numpy core's passes on one
device, ``arithmetic`` numpy's division where torch's differs; ``vector``: its batched face,
``TorchFleetVectorEnv``), for sampling on a GPU. Needs torch; the numpy
core stays the default and never imports it."""

try:
    import torch  # noqa: F401
except ImportError as error:
    raise ImportError(f"masp.envs.fleet.torch_core needs torch: pip install torch ({error})") from error

from .vector import TorchFleetVectorEnv

__all__ = ["TorchFleetVectorEnv"]

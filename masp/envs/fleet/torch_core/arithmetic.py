"""numpy's float arithmetic on a torch device, where torch's differs: a true division by a number."""

from __future__ import annotations

import functools

import torch


@functools.cache
def _divisor(by: float, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.tensor(by, dtype=dtype, device=device)  # made once: a copy to a GPU waits for it


def divided(values: torch.Tensor, by: float, dtype: torch.dtype) -> torch.Tensor:
    """``values / by`` in ``dtype`` as numpy divides: by a tensor, since a GPU divides by a Python number with a
    product by its reciprocal, which can differ in the last bit."""
    return values.to(dtype) / _divisor(by, dtype, values.device)

"""A stand-in for a second device on a machine with only a CPU: torch's ``meta`` device.

A meta tensor has a shape, a dtype and a device but no data, and an op that mixes it with a CPU tensor raises "Tensor on
device cpu is not on the expected device meta": so a training step whose model and batches are on ``meta`` finds every
tensor the code makes on the CPU where it should have made it on the model's device, as a CUDA run would. What a meta
tensor cannot do is a host read (``bool``, ``item``, ``tolist``) or an op whose output size depends on the values
(``bincount``, ``nonzero``); ``HostReads`` answers those with fixed values (``truth`` for every ``bool``, so a run with
each value takes both sides of the code's data-dependent branches), which is enough to check placement, not numbers.
"""

from __future__ import annotations

import torch
from torch.overrides import TorchFunctionMode


class HostReads(TorchFunctionMode):
    """Within it, host reads of meta tensors give ``truth`` (bool) or 0, ``bincount`` zeros of its ``minlength`` and
    ``nonzero`` every row."""

    def __init__(self, truth: bool = False):
        super().__init__()
        self.truth = truth

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        t = args[0] if args else None
        if isinstance(t, torch.Tensor) and t.device.type == "meta":
            name = getattr(func, "__name__", "")
            if name == "__bool__":
                return self.truth
            if name in ("item", "__float__", "__int__", "__index__"):
                return 0
            if name == "tolist":
                return torch.zeros(t.shape).tolist()
            if func is torch.bincount:
                return torch.zeros(kwargs.get("minlength", 0), dtype=torch.long, device="meta")
            if func is torch.nonzero:
                return torch.zeros(t.numel(), t.dim(), dtype=torch.long, device="meta")
        return func(*args, **kwargs)

"""Dropout whose CPU masks cost about a third of torch's, for training the IRIS policies on a CPU.

torch draws a CPU dropout mask one `bernoulli_` element at a time (16-26 ns per element on this project's 2-core
machine). The 28 dropout layers of act_goal_cvae's transformer draw ~5.4 M mask elements per batch of 32, and
`torch.profiler` put `bernoulli_` at a sixth of a training step on one core (146 of 852 ms). NumPy's PCG64 fills a
float32 array at ~4 ns per element, so here the mask is ``uniform >= p`` from a NumPy generator, scaled by 1 / (1 − p):
the distribution of `nn.Dropout`. A dropout of 480 × 1024 values: 2.9 ms against torch's 7.7 ms. The generator is
seeded from torch's default generator on every call, so `torch.manual_seed` still decides the masks (and LeRobot's
`--seed` with it). In eval mode, and for tensors on any other device (where torch's own kernel is fast), it is
`nn.Dropout` itself.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

_SEED_LIMIT = 2**63 - 1


class FastCpuDropout(nn.Dropout):
    """`nn.Dropout` with NumPy-drawn masks for CPU tensors in training (see the module docstring)."""

    def forward(self, input: Tensor) -> Tensor:
        if not self.training or self.inplace or input.device.type != "cpu" or not 0.0 < self.p < 1.0:
            return super().forward(input)
        seed = int(torch.randint(_SEED_LIMIT, (), dtype=torch.int64))
        uniform = np.random.Generator(np.random.PCG64(seed)).random(input.shape, dtype=np.float32)
        keep = torch.from_numpy(uniform).ge_(self.p).mul_(1.0 / (1.0 - self.p))
        return input * keep.to(input.dtype)


def use_fast_dropout(module: nn.Module) -> nn.Module:
    """Replace every `nn.Dropout` in ``module`` (in place) by `FastCpuDropout` with the same p; returns ``module``.

    Dropout layers hold no parameters, so checkpoints are unchanged. The attention-weight dropout inside
    `nn.MultiheadAttention` is a functional call, not a module, and stays torch's (its tensors are small).
    """
    for parent in module.modules():
        for name, child in list(parent.named_children()):
            if type(child) is nn.Dropout:
                setattr(parent, name, FastCpuDropout(child.p, child.inplace))
    return module

"""The optimizer the IRIS policies train with: LeRobot's AdamW, run by torch's fused kernel.

`torch.optim.AdamW` picks its for-loop implementation for CPU parameters: a few small ops per parameter tensor,
looped in Python over act_goal_cvae's 140 tensors. The fused kernel does the same update in one pass. One AdamW step
of the 7.9 M trainable parameters on one core here: 20 ms fused vs 85 ms looped (`torch.optim.AdamW`, the same
gradients), about a tenth of a training step saved. torch supports it on CPU, CUDA, MPS and XPU.

Registered as the optimizer type ``fused_adamw``, which a run's ``train_config.json`` records, so that a resumed run
builds the same optimizer. The IRIS policies' training preset (``--policy.optimizer_fused``, default true) sets
``fused``; with false the same config builds LeRobot's looped AdamW.
"""

from dataclasses import dataclass

from lerobot.optim import AdamWConfig, OptimizerConfig


@OptimizerConfig.register_subclass("fused_adamw")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """LeRobot's `AdamWConfig` with torch's ``fused`` flag (passed through to `torch.optim.AdamW` by its `build`)."""

    fused: bool = True

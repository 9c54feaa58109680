"""Decode each image frame of a LeRobot dataset once per process, not once per training window that holds it.

A training sample of ACT-CVAE reads 10 frames of its camera: 8 of history and the episode's last frame as the goal.
Each frame is in 8 windows and the goal frame in every window of its episode, so the stock reader decodes every PNG
dozens of times an epoch. With the backbone features cached, that decoding (PIL and ``ToTensor``, ~4 ms per 224²
frame here) is most of what a DataLoader worker does. Keeping the frames took ``lerobot-train`` from 32.2 to 37.4
samples/s on this 2-core CPU (``benchmarks/bench_lerobot_train.py``, column-wise reads both).

This keeps the decoded frames of image keys (not video keys) in memory as uint8. That is what an 8-bit PNG holds, and
LeRobot's tensor is exactly ``uint8 / 255`` in float32, so a kept frame comes back bit for bit the same. Frames that
uint8 cannot hold exactly (16-bit depth maps, float images) are not kept. A frame is kept under the reader's
``hf_dataset`` object and its row: a reloaded or re-filtered dataset starts afresh.

The budget is per process (each DataLoader worker holds its own frames): ``LEROBOT_IRIS_FRAME_CACHE_MB``, default
1024 MiB, about 7,100 frames of 224 × 224 RGB. 0 turns the cache off. Once the budget is spent, further frames are
decoded on every read, as before, and not kept. ``lerobot-train`` keeps its workers between epochs
(``persistent_workers``, its default), so after the first epoch the frames are read from memory.
"""

from __future__ import annotations

import os
import weakref

import torch
from torch import Tensor

BUDGET_ENV = "LEROBOT_IRIS_FRAME_CACHE_MB"
DEFAULT_BUDGET_MB = 1024


class _KeptFrames:
    """The frames kept for one dataset reader: per key, the dataset they were read from and {row: uint8 pixels}."""

    def __init__(self):
        self._by_key: dict[str, tuple[object, dict[int, Tensor]]] = {}
        self.nbytes = 0

    def frames(self, key: str, dataset) -> dict[int, Tensor]:
        """The kept frames of ``key`` read from ``dataset``; those read from a dataset since replaced are released."""
        entry = self._by_key.get(key)
        if entry is None or entry[0] is not dataset:
            if entry is not None:
                self.nbytes -= sum(pixels.nbytes for pixels in entry[1].values())
            entry = self._by_key[key] = (dataset, {})
        return entry[1]

    def keep(self, frames: dict[int, Tensor], row: int, pixels: Tensor) -> None:
        frames[row] = pixels
        self.nbytes += pixels.nbytes


# The kept frames of every live reader of this process: a reader's go when it is garbage-collected, and so does their
# share of the budget. A forked DataLoader worker starts with its parent's.
_live: weakref.WeakSet[_KeptFrames] = weakref.WeakSet()


def budget_bytes() -> int:
    """The byte budget of this process, from ``LEROBOT_IRIS_FRAME_CACHE_MB``; a clear error for a bad value."""
    raw = os.environ.get(BUDGET_ENV)
    if raw is None or raw.strip() == "":
        return DEFAULT_BUDGET_MB * 2**20
    try:
        megabytes = float(raw)
    except ValueError:
        megabytes = -1.0
    if not megabytes >= 0:  # also refuses NaN
        raise ValueError(f"{BUDGET_ENV}={raw!r}: expected a size in MiB, ≥ 0 (0 turns the decoded-frame cache off)")
    return int(megabytes * 2**20)


def held_bytes() -> int:
    """Bytes of decoded frames this process holds, over all live dataset readers."""
    return sum(kept.nbytes for kept in _live)


def as_exact_uint8(frame: Tensor) -> Tensor | None:
    """The uint8 tensor whose ``/ 255`` in float32 is ``frame`` bit for bit, or None if there is none."""
    if frame.dtype != torch.float32:
        return None
    pixels = frame.mul(255).round_()
    if pixels.min() < 0 or pixels.max() > 255:
        return None
    pixels = pixels.to(torch.uint8)
    return pixels if torch.equal(from_uint8(pixels), frame) else None


def from_uint8(pixels: Tensor) -> Tensor:
    """LeRobot's image tensor from its 8-bit pixels: what ``ToTensor`` computes from the decoded PNG."""
    return pixels.to(torch.float32).div_(255)


def read_frames(reader, key: str, rows: list[int], decode_rows) -> Tensor:
    """The float32 frames of image ``key`` at ``rows`` of ``reader.hf_dataset``, stacked, decoding only those not kept.

    ``decode_rows(rows)`` decodes a list of distinct rows and returns their frames in that order. Repeated rows (the
    reader pads an episode's start by repeating its first frame) are decoded once.
    """
    budget = budget_bytes()
    if budget == 0:
        return torch.stack(list(decode_rows(rows)))
    kept = _kept_frames_of(reader)
    frames = kept.frames(key, reader.hf_dataset)
    missing = sorted({row for row in rows if row not in frames})
    if not missing:
        # Every frame kept (each one after the first epoch): stack the uint8 pixels and convert once, a quarter of the
        # bytes to stack and one conversion per window instead of one per frame. Elementwise, so the same values.
        return from_uint8(torch.stack([frames[row] for row in rows]))
    decoded = dict(zip(missing, decode_rows(missing), strict=True))
    room = budget - held_bytes()
    for row, frame in decoded.items():
        pixels = as_exact_uint8(frame)
        if pixels is not None and pixels.nbytes <= room:
            kept.keep(frames, row, pixels)
            room -= pixels.nbytes
    return torch.stack([decoded[row] if row in decoded else from_uint8(frames[row]) for row in rows])


def _kept_frames_of(reader) -> _KeptFrames:
    kept = reader.__dict__.get("_iris_decoded_frames")
    if kept is None:
        kept = reader.__dict__["_iris_decoded_frames"] = _KeptFrames()
        _live.add(kept)
    return kept

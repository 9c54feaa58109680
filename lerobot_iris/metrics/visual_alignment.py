"""Visual alignment S_vis: cosine similarity of ResNet-18 global-average-pooled features of the last frame and the
goal image (224 px, ImageNet normalisation), as the paper defines it (iris_facts.md §8).

The score only means something with ImageNet weights. They are looked up offline (a path given explicitly, or
torchvision's cache ``$TORCH_HOME/hub/checkpoints/resnet18-f37072fd.pth``); when they are not there the metric is
reported as unavailable (None) and is never computed with random weights.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

RESNET18_IMAGENET_FILE = "resnet18-f37072fd.pth"  # torchvision's ResNet18_Weights.IMAGENET1K_V1
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def imagenet_weights_path(explicit: str | Path | None = None) -> Path | None:
    """The ResNet-18 ImageNet weights file if it exists locally, else None."""
    if explicit is not None:
        path = Path(explicit)
        return path if path.is_file() else None
    import torch

    cached = Path(torch.hub.get_dir()) / "checkpoints" / RESNET18_IMAGENET_FILE
    return cached if cached.is_file() else None


class VisualAlignment:
    """Computes S_vis; ``available`` is False (and ``score`` returns None) without ImageNet weights."""

    def __init__(self, weights: str | Path | None = None, device: str = "cpu"):
        self.weights_path = imagenet_weights_path(weights)
        self.device = device
        self.reason = (
            None
            if self.weights_path
            else (
                f"ResNet-18 ImageNet weights not found ({weights or 'torchvision cache: ' + RESNET18_IMAGENET_FILE}); "
                "S_vis is reported as unavailable rather than computed with random weights"
            )
        )

    @property
    def available(self) -> bool:
        return self.weights_path is not None

    @functools.cached_property
    def _model(self):
        import torch
        import torchvision

        model = torchvision.models.resnet18(weights=None)
        model.load_state_dict(torch.load(self.weights_path, map_location="cpu", weights_only=True))
        model.fc = torch.nn.Identity()  # keep the 512-d global-average-pooled features
        return model.eval().to(self.device)

    def features(self, images: np.ndarray) -> np.ndarray:
        """512-d GAP features of HWC uint8 images (N, H, W, 3), resized to 224 x 224."""
        import torch
        import torch.nn.functional as F

        x = torch.as_tensor(np.asarray(images), dtype=torch.float32, device=self.device).permute(0, 3, 1, 2) / 255.0
        x = F.interpolate(x, size=(224, 224), mode="bilinear", align_corners=False, antialias=True)
        mean = torch.tensor(IMAGENET_MEAN, device=self.device).view(1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD, device=self.device).view(1, 3, 1, 1)
        with torch.inference_mode():
            return self._model((x - mean) / std).cpu().numpy()

    def score(self, last_frame: np.ndarray, goal: np.ndarray) -> float | None:
        if not self.available:
            return None
        a, b = self.features(np.stack([last_frame, goal]))
        return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12))

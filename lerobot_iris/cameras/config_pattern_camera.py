"""Configuration of the synthetic camera (``type: iris_pattern``).

Why it exists: LeRobot's ``OpenCVCamera`` cannot play a video file in a recording. It insists on setting the capture
width, height and fps, which a file capture refuses (``failed to set capture_width=640``), and without those settings
it reads the file as fast as it decodes and fails at its end. This camera produces frames at ``fps`` in a background
thread, like a real camera, either a moving test pattern or, with ``video_path``, the frames of a video file played in a
loop at ``fps``. It serves tests, benchmarks and dry runs of ``lerobot-record`` on the emulator.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.cameras.configs import CameraConfig


@CameraConfig.register_subclass("iris_pattern")
@dataclass
class PatternCameraConfig(CameraConfig):
    fps: int | None = 30
    width: int | None = 640
    height: int | None = 480
    # A video file to loop (any format OpenCV reads); None renders a moving test pattern.
    video_path: str | None = None

    def __post_init__(self):
        for name in ("fps", "width", "height"):
            value = getattr(self, name)
            if value is None or value <= 0:
                raise ValueError(f"PatternCameraConfig.{name} must be a positive number, got {value!r}")

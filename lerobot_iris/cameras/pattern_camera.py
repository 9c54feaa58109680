"""The synthetic camera: frames at a steady rate from a background thread, a test pattern or a looped video file.

The pattern is a colour gradient with a bar that sweeps once a second and the frame number encoded in the top-left
block, so a test can tell frames apart and see that they advance. Frames are RGB uint8, (height, width, 3).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
from lerobot.cameras.camera import Camera
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from lerobot_iris.cameras.config_pattern_camera import PatternCameraConfig


class PatternCamera(Camera):
    def __init__(self, config: PatternCameraConfig):
        super().__init__(config)
        self.config = config
        self._capture = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._new_frame = threading.Event()
        self._frame: np.ndarray | None = None
        self._timestamp: float | None = None
        self.frame_index = 0
        h, w = config.height, config.width
        yy, xx = np.mgrid[0:h, 0:w]
        self._background = np.stack(
            [(xx * 255 // max(w - 1, 1)), (yy * 255 // max(h - 1, 1)), np.full_like(xx, 96)], axis=-1
        ).astype(np.uint8)

    def __str__(self) -> str:
        return f"PatternCamera({self.config.video_path or 'test pattern'})"

    @property
    def is_connected(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @staticmethod
    def find_cameras() -> list[dict[str, Any]]:
        return []  # nothing to discover: it is configured, not plugged in

    def connect(self, warmup: bool = True) -> None:
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        if self.config.video_path is not None:
            import cv2

            self._capture = cv2.VideoCapture(self.config.video_path)
            if not self._capture.isOpened():
                raise ConnectionError(f"{self}: OpenCV cannot open {self.config.video_path!r}")
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"{self}", daemon=True)
        self._thread.start()
        if warmup:
            self.async_read(timeout_ms=2000)

    def _render(self) -> np.ndarray:
        if self._capture is None:
            w = self.config.width
            frame = self._background.copy()
            x = int((self.frame_index % self.config.fps) / self.config.fps * w)
            frame[:, x : x + max(w // 32, 1)] = 255
            frame[:8, :8] = np.uint8(self.frame_index % 256)
            return frame
        import cv2

        ok, bgr = self._capture.read()
        if not ok:  # end of the file: loop
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, bgr = self._capture.read()
            if not ok:
                raise RuntimeError(f"{self}: {self.config.video_path!r} has no readable frames")
        if bgr.shape[:2] != (self.config.height, self.config.width):
            bgr = cv2.resize(bgr, (self.config.width, self.config.height), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def _run(self) -> None:
        period = 1.0 / self.config.fps
        next_t = time.perf_counter()
        while not self._stop.is_set():
            frame = self._render()
            with self._lock:
                self._frame, self._timestamp = frame, time.perf_counter()
                self.frame_index += 1
            self._new_frame.set()
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.perf_counter()

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")

    def read(self) -> np.ndarray:
        return self.async_read()

    def async_read(self, timeout_ms: float = 200) -> np.ndarray:
        self._require_connected()
        if not self._new_frame.wait(timeout_ms / 1000):
            raise TimeoutError(f"{self}: no new frame within {timeout_ms} ms")
        with self._lock:
            self._new_frame.clear()
            return self._frame

    def read_latest(self, max_age_ms: int = 500) -> np.ndarray:
        self._require_connected()
        with self._lock:
            frame, timestamp = self._frame, self._timestamp
        if frame is None or timestamp is None:
            raise RuntimeError(f"{self} has not produced a frame yet")
        age_ms = (time.perf_counter() - timestamp) * 1e3
        if age_ms > max_age_ms:
            raise TimeoutError(f"{self}: latest frame is {age_ms:.0f} ms old (max {max_age_ms} ms)")
        return frame

    def disconnect(self) -> None:
        if self._thread is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._thread = None
        if self._capture is not None:
            self._capture.release()
            self._capture = None

"""Metrics on synthetic trajectories with known answers."""

import math

import numpy as np
import pytest

from lerobot_iris.kinematics import IrisKinematics
from lerobot_iris.metrics import (
    EpisodeRecord,
    cartesian_jerk,
    compute_episode_metrics,
    framing_errors,
    path_length,
    subject_retention_rate,
    summarize,
)
from lerobot_iris.metrics.visual_alignment import VisualAlignment


def test_jerk_of_a_cubic_is_exact_at_any_sampling():
    for times in (np.arange(0, 2, 1 / 30), np.sort(np.random.default_rng(0).uniform(0, 2, 50))):
        p = np.stack([times**3, 2 * times**3 - times, np.zeros_like(times)], axis=1)
        # d³/dt³ = (6, 12, 0): norm 6·√5 everywhere.
        assert cartesian_jerk(p, times) == pytest.approx(6 * math.sqrt(5), rel=1e-6)


def test_jerk_uses_the_true_interval():
    """The reference divides by 0.1 s at 30 Hz; ours scales as 1/dt³ with the real interval."""
    t = np.arange(0, 1, 1 / 30)
    p = np.stack([np.sin(2 * np.pi * t), np.zeros_like(t), np.zeros_like(t)], axis=1)
    slow = cartesian_jerk(p, 2 * t)  # the same samples taken twice as slowly
    assert cartesian_jerk(p, t) == pytest.approx(8 * slow, rel=1e-9)
    # d³/dt³ sin(2πt) = -(2π)³ cos(2πt); each estimate sits at the middle of its four samples.
    exact = np.mean(np.abs((2 * np.pi) ** 3 * np.cos(2 * np.pi * (t[:-3] + 1.5 / 30))))
    assert cartesian_jerk(p, t) == pytest.approx(exact, rel=0.01)
    assert math.isnan(cartesian_jerk(p[:3], t[:3]))
    with pytest.raises(ValueError):
        cartesian_jerk(p, t[::-1])


def test_path_length_of_a_square():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], dtype=float)
    assert path_length(square) == pytest.approx(4.0)


def test_framing_error_and_srr_of_a_scripted_path():
    w, h = 200, 100
    px = np.array(
        [
            [100, 50],  # centre: in, error 0
            [60, 50],  # x = 0.3 W: in, error 40
            [49, 50],  # x < 0.25 W: out
            [100, 76],  # y > 0.75 H: out
            [np.nan, np.nan],  # not visible: a miss
        ]
    )
    errors = framing_errors(px, w, h)
    np.testing.assert_allclose(errors[:4], [0, 40, 51, 26])
    assert math.isnan(errors[4])
    assert subject_retention_rate(px, w, h) == pytest.approx(2 / 5)


def test_episode_metrics_and_summary():
    kin = IrisKinematics()
    t = np.arange(0, 2, 1 / 30)
    q = np.zeros((t.size, 6))
    q[:, 1] = 0.2 * t  # constant joint speed: a circular arc of the end effector
    px = np.tile([112.0, 112.0], (t.size, 1))
    px[-1] = [132.0, 112.0]
    record = EpisodeRecord(
        method="m",
        task="push_in",
        seed=0,
        timestamps=t,
        joint_positions=q,
        target_px=px,
        width=224,
        height=224,
        success=True,
        collision=False,
        latencies_s=np.array([0.01, 0.03, 0.02]),
    )
    m = compute_episode_metrics(record, kin)
    radius = np.linalg.norm(kin.position(np.zeros(6))[1:] - [0, 0.3077])  # ee distance from the joint2 axis
    assert m.path_length == pytest.approx(radius * 0.2 * t[-1], rel=1e-3)
    assert m.jerk == pytest.approx(radius * 0.2**3, rel=1e-2)  # |d³/dt³| of a uniform circle: r ω³
    assert m.framing_error_last == pytest.approx(20.0)
    assert m.srr == 1.0 and m.latency_ms == pytest.approx(20.0)
    assert m.s_vis is None
    row = summarize([m, m])
    assert row["success_rate"] == 1.0 and row["episodes"] == 2 and row["s_vis"] is None


def test_visual_alignment_is_unavailable_without_imagenet_weights(tmp_path):
    va = VisualAlignment(weights=tmp_path / "missing.pth")
    assert not va.available and "unavailable" in va.reason
    image = np.zeros((8, 8, 3), np.uint8)
    assert va.score(image, image) is None

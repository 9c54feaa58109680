"""``iris-lowlevel-eval`` (the paper's §VI-A) in a shortened run on the emulated MuJoCo arm: the figures exist, are
finite, and are plausible for a stiff arm without gravity compensation (sub-millimetre to millimetre repeatability,
centimetre tracking)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lerobot_iris.kinematics import IrisKinematics
from lerobot_iris.scripts import lowlevel_eval


def test_waypoints_and_circle_are_reachable_within_the_limits():
    kin = IrisKinematics()
    assert all(kin.within_limits(q) for q in lowlevel_eval.WAYPOINTS)
    points = np.array([kin.position(q) for q in lowlevel_eval.WAYPOINTS])
    assert min(np.linalg.norm(a - b) for i, a in enumerate(points) for b in points[i + 1 :]) > 0.1
    p = lowlevel_eval.circle_point(math.pi / 1.0, 1.0)  # half a turn at 1 rad/s: the bottom of the circle
    np.testing.assert_allclose(p, lowlevel_eval.CIRCLE_CENTRE - [0, 0, lowlevel_eval.CIRCLE_RADIUS], atol=1e-12)
    np.testing.assert_allclose(lowlevel_eval.cosine_blend(np.zeros(6), np.ones(6), 0.5), 0.5)


def test_a_rest_threshold_that_can_never_be_met_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        lowlevel_eval.main(["--emulator", "--rest-mm", "0"])
    assert info.value.code == 2 and "--rest-mm must be > 0" in capsys.readouterr().err


@pytest.mark.slow
def test_shortened_lowlevel_eval_on_the_emulator(tmp_path, capsys):
    out = tmp_path / "lowlevel.json"
    args = [
        "--emulator",
        "--cycles",
        "2",
        "--segment-s",
        "2.0",
        "--dwell-s",
        "0.5",
        "--rest-mm",  # measured at rest: on a loaded machine a fixed dwell measures the load, not the arm
        "0.05",
        "--loops",
        "0.5",
        "--angular-speed",
        "1.0",
        "--approach-s",
        "3",
        "--settle-s",
        "0.3",
        "--out",
        str(out),
    ]
    assert lowlevel_eval.main(args) == 0
    report = capsys.readouterr().out
    assert "repeatability wp3 (mm)" in report and "circle RMSE (cm)" in report and "1.53" in report
    results = json.loads(out.read_text())
    rep = results["repeatability_mm"]
    assert set(rep) == {"start", "wp2", "wp3", "wp4"}
    assert results["visits_not_at_rest"] == 0 and 0.1 <= results["rest_hold_s"]["mean"] <= results["rest_hold_s"]["max"]
    assert 0 <= results["command_lateness_ms"]["p50"] <= results["command_lateness_ms"]["max"]
    # Short segments saturate the ramp, so a 2-cycle run is looser than the full one (0.03 mm max on the emulator).
    assert all(math.isfinite(v) and 0 <= v < 5.0 for v in rep.values()), rep
    assert math.isfinite(results["repeatability_max_mm"]) and results["repeatability_max_mm"] < 10.0
    assert all(len(p) == 2 for p in results["positions_m"].values())
    assert 0.0 < results["circle_rmse_cm"] < 5.0 and results["circle_rmse_cm"] <= results["circle_max_cm"] < 8.0
    assert results["ik_max_error_mm"] < 1.0
    emulator = results["emulator"]  # the emulator's own account of how it kept to the wall clock
    assert 0 < emulator["real_time_factor"] <= 1.05 and emulator["sim_time_s"] > 10
    assert "emulator real-time factor" in report

"""The open-loop chunk error (`iris-chunk-error`): its maths on known answers, then the CLI on a saved checkpoint."""

import json

import numpy as np
import pytest
from act_goal_cvae_helpers import load_dataset, make_cfg, make_policy_and_processors

from lerobot_iris.evaluation.chunk_error import summarize_chunks
from lerobot_iris.scripts import chunk_error as chunk_error_cli


def synthetic_chunks(n=40, h=5, a=3, seed=0):
    rng = np.random.default_rng(seed)
    q_now = rng.normal(0, 1, (n, a))
    velocity = rng.normal(0, 0.05, (n, 1, a))
    target = q_now[:, None] + velocity * np.arange(1, h + 1)[None, :, None]
    valid = np.ones((n, h), dtype=bool)
    valid[:5, 3:] = False  # chunks that ran past their episode's end
    return q_now, target, valid


def test_a_perfect_prediction_has_no_error_and_r2_of_one():
    q_now, target, valid = synthetic_chunks()
    report = summarize_chunks(q_now, target, target, valid)
    assert report.rmse == 0.0 and report.samples == 40
    assert np.allclose(report.displacement_r2, 1.0)
    assert report.hold_rmse > 0


def test_holding_still_scores_the_hold_baseline_and_no_better_than_the_mean():
    q_now, target, valid = synthetic_chunks()
    hold = np.repeat(q_now[:, None], target.shape[1], axis=1)
    report = summarize_chunks(q_now, target, hold, valid)
    assert report.rmse == pytest.approx(report.hold_rmse)
    assert all(r <= 0.0 for r in report.displacement_r2)
    # The known answer: the RMS of the displacements over the valid steps.
    displacement = (target - q_now[:, None])[valid]
    assert report.hold_rmse == pytest.approx(float(np.sqrt((displacement**2).mean())))


def test_padded_steps_are_ignored_and_a_half_way_prediction_scores_between():
    q_now, target, valid = synthetic_chunks()
    predicted = target.copy()
    predicted[~valid] = 1e6  # whatever the policy says past the episode's end does not count
    assert summarize_chunks(q_now, target, predicted, valid).rmse == 0.0
    half = q_now[:, None] + 0.5 * (target - q_now[:, None])
    report = summarize_chunks(q_now, target, half, valid)
    assert report.rmse == pytest.approx(0.5 * report.hold_rmse)
    assert np.allclose(report.displacement_r2, 0.75, atol=0.05)  # 1 - 0.25 * Σd² / Σ(d - mean)², mean ≈ 0


def test_data_that_does_not_move_is_reported_not_divided_by():
    q_now = np.zeros((4, 2))
    target = np.zeros((4, 3, 2))
    report = summarize_chunks(q_now, target, target + 0.1, np.ones((4, 3), dtype=bool))
    assert report.hold_rmse == 0.0 and report.rmse == pytest.approx(0.1)
    assert np.isnan(report.displacement_r2).all()
    assert "the data does not move" in report.format()


def test_mismatched_shapes_and_chunks_without_a_valid_step_are_refused():
    q_now, target, valid = synthetic_chunks()
    with pytest.raises(ValueError, match="shapes"):
        summarize_chunks(q_now, target, target[:, :-1], valid)
    bad = valid.copy()
    bad[0] = False
    with pytest.raises(ValueError, match="first step"):
        summarize_chunks(q_now, target, target, bad)


@pytest.mark.slow
def test_cli_on_a_saved_checkpoint_reports_the_datasets_own_hold_baseline(tiny_dataset_root, tmp_path, capsys):
    cfg = make_cfg(chunk_size=5, n_obs_steps=3)
    policy, pre, post = make_policy_and_processors(load_dataset(tiny_dataset_root, cfg), cfg)
    checkpoint = tmp_path / "checkpoint"
    for part in (policy, pre, post):
        part.save_pretrained(checkpoint)

    out = tmp_path / "report.json"
    argv = ["--policy", str(checkpoint), "--dataset-root", str(tiny_dataset_root), "--repo-id", "local/tiny"]
    chunk_error_cli.main([*argv, "--episodes", "1", "2", "--samples", "12", "--seed", "3", "--out", str(out)])
    report = json.loads(out.read_text())
    assert "holding still" in capsys.readouterr().out
    assert report["samples"] == 12 and len(report["displacement_r2"]) == 5
    assert np.isfinite(report["rmse"]) and report["rmse"] > 0

    # The hold baseline recomputed from the raw columns of the same frames: episodes 1 and 2, the same seeded draw.
    ds = load_dataset(tiny_dataset_root)
    columns = ds.hf_dataset.with_format(None)
    episode = np.array(columns["episode_index"])
    rows = np.flatnonzero(np.isin(episode, [1, 2]))
    picked = rows[np.random.default_rng(3).choice(len(rows), size=12, replace=False)]
    state, action = np.array(columns["observation.state"]), np.array(columns["action"])
    errors = []
    for i in picked:
        last = rows[episode[rows] == episode[i]].max()
        chunk = action[[min(i + k, last) for k in range(5)]]
        errors.append(((chunk - state[i, :6]) ** 2)[: last - i + 1])
    assert report["hold_rmse"] == pytest.approx(float(np.sqrt(np.concatenate(errors).mean())), rel=1e-5)

    with pytest.raises(SystemExit):
        chunk_error_cli.main([*argv, "--samples", "0"])

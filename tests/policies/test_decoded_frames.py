"""Decoded frames kept in memory (lerobot_iris.compat.decoded_frames): the same samples, each frame decoded once."""

import gc

import pytest
import torch
from act_goal_cvae_helpers import assert_same_samples, load_dataset, make_cfg
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_iris.compat import dataset_columns, decoded_frames

CAMERA = "observation.images.wrist"
SAMPLES = (0, 5, 6, 17, 40, 41, 95)  # overlapping windows, episode starts (padded) and the last frame


@pytest.fixture(autouse=True)
def column_wise_reader():
    assert dataset_columns.apply()  # as importing lerobot_iris does in lerobot-train
    gc.collect()  # readers of earlier tests go now, not while a test counts the bytes held


def _read(ds, count_decodes) -> tuple[list[dict], int]:
    count_decodes[0] = 0
    items = [ds[i] for i in SAMPLES]
    return items, count_decodes[0]


def test_kept_frames_give_the_same_samples_and_each_frame_is_decoded_once(
    tiny_dataset_root, count_decodes, monkeypatch
):
    monkeypatch.setenv(decoded_frames.BUDGET_ENV, "0")
    reference, decodes_uncached = _read(load_dataset(tiny_dataset_root, make_cfg()), count_decodes)
    monkeypatch.delenv(decoded_frames.BUDGET_ENV)

    ds = load_dataset(tiny_dataset_root, make_cfg())  # 8 history frames + the goal frame per sample
    first, decodes_first = _read(ds, count_decodes)
    again, decodes_again = _read(ds, count_decodes)
    assert_same_samples(reference, first)
    assert_same_samples(reference, again)
    # Without the cache: each sample's own row + its 9 window frames. With it, the first pass decodes each distinct
    # frame once (windows overlap and repeat padded frames), the second pass only each sample's own row.
    assert decodes_uncached == len(SAMPLES) * 10
    assert decodes_first < decodes_uncached
    assert decodes_again == len(SAMPLES)
    assert decoded_frames.held_bytes() > 0


def test_a_kept_frame_is_a_copy_the_caller_may_change(tiny_dataset_root):
    ds = load_dataset(tiny_dataset_root, make_cfg())
    expected = ds[5][CAMERA].clone()
    ds[5][CAMERA].mul_(0)  # an in-place image transform, say
    torch.testing.assert_close(ds[5][CAMERA], expected, rtol=0, atol=0)


def test_the_budget_bounds_what_is_kept_and_frames_beyond_it_are_decoded_as_before(
    tiny_dataset_root, count_decodes, monkeypatch
):
    monkeypatch.setenv(decoded_frames.BUDGET_ENV, "0")
    reference, _ = _read(load_dataset(tiny_dataset_root, make_cfg()), count_decodes)
    frame_bytes = reference[0][CAMERA][0].numel()  # one uint8 frame
    held_elsewhere = decoded_frames.held_bytes()  # readers of other tests not yet collected
    budget_mb = (held_elsewhere + 3.5 * frame_bytes) / 2**20
    monkeypatch.setenv(decoded_frames.BUDGET_ENV, str(budget_mb))

    ds = load_dataset(tiny_dataset_root, make_cfg())
    first, _ = _read(ds, count_decodes)
    again, decodes_again = _read(ds, count_decodes)
    assert_same_samples(reference, first)
    assert_same_samples(reference, again)
    assert decoded_frames.held_bytes() - held_elsewhere == 3 * frame_bytes
    assert decodes_again > len(SAMPLES)  # most frames did not fit, and are decoded again


def test_a_replaced_dataset_releases_its_frames(tiny_dataset_root):
    ds = load_dataset(tiny_dataset_root, make_cfg())
    before = decoded_frames.held_bytes()
    ds[5]
    held = decoded_frames.held_bytes() - before
    assert held > 0
    reader = next(value for value in vars(ds).values() if isinstance(value, DatasetReader))
    reader.hf_dataset = reader.hf_dataset.select(range(len(reader.hf_dataset)))  # a new dataset object
    ds[3]
    assert decoded_frames.held_bytes() - before < held  # the old frames went; frames 0..3 of the new one came


@pytest.mark.parametrize("value", ["-1", "lots", "nan"])
def test_a_bad_budget_is_refused_by_name(monkeypatch, value):
    monkeypatch.setenv(decoded_frames.BUDGET_ENV, value)
    with pytest.raises(ValueError, match=decoded_frames.BUDGET_ENV):
        decoded_frames.budget_bytes()


def test_the_budget_is_read_in_mebibytes(monkeypatch):
    monkeypatch.delenv(decoded_frames.BUDGET_ENV, raising=False)
    assert decoded_frames.budget_bytes() == decoded_frames.DEFAULT_BUDGET_MB * 2**20
    monkeypatch.setenv(decoded_frames.BUDGET_ENV, "1.5")
    assert decoded_frames.budget_bytes() == 3 * 2**19


def test_only_frames_uint8_holds_exactly_are_kept():
    pixels = torch.randint(0, 256, (3, 4, 5), dtype=torch.uint8)
    as_lerobot_makes_it = pixels.to(torch.float32).div(255)
    kept = decoded_frames.as_exact_uint8(as_lerobot_makes_it)
    assert torch.equal(kept, pixels)
    assert torch.equal(decoded_frames.from_uint8(kept), as_lerobot_makes_it)
    assert decoded_frames.as_exact_uint8(torch.full((1, 2, 2), 0.5)) is None  # not k / 255
    assert decoded_frames.as_exact_uint8(torch.full((1, 2, 2), 850.0)) is None  # a depth map in millimetres
    assert decoded_frames.as_exact_uint8(as_lerobot_makes_it.double()) is None


CHILD = """
import pickle, sys
import datasets.features.image as hf_image
calls = [0]
original = hf_image.Image.decode_example
def counted(self, *args, **kwargs):
    calls[0] += 1
    return original(self, *args, **kwargs)
hf_image.Image.decode_example = counted
imported_before = "lerobot_iris" in sys.modules
with open(sys.argv[1], "rb") as f:
    ds = pickle.load(f)
from lerobot.datasets.dataset_reader import DatasetReader
passes = []
for _ in range(2):
    calls[0] = 0
    items = [ds[i] for i in {samples}]
    passes.append(calls[0])
print(imported_before, DatasetReader._query_hf_dataset.__module__, *passes)
"""


@pytest.mark.parametrize("read_in_parent", [False, True])
def test_a_dataset_pickled_into_a_fresh_interpreter_brings_the_fix_along(tiny_dataset_root, tmp_path, read_in_parent):
    """lerobot-train's DataLoader workers are spawned: fresh interpreters that only unpickle the dataset."""
    import pickle
    import subprocess
    import sys

    ds = load_dataset(tiny_dataset_root, make_cfg())
    if read_in_parent:
        ds[5]  # the parent's column views and kept frames must not travel (nor be what imports the fix)
    path = tmp_path / "dataset.pkl"
    path.write_bytes(pickle.dumps(ds))
    child = subprocess.run(
        [sys.executable, "-c", CHILD.format(samples=SAMPLES), str(path)], capture_output=True, text=True, timeout=300
    )
    assert child.returncode == 0, child.stderr[-3000:]
    imported_before, query_module, decodes_first, decodes_again = child.stdout.split()[-4:]
    assert imported_before == "False"
    assert query_module == dataset_columns.__name__
    assert int(decodes_first) < len(SAMPLES) * 10
    assert int(decodes_again) == len(SAMPLES)

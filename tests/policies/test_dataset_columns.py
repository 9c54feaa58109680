"""The fix for LeRobot 0.6.1's dataset reader (lerobot_iris.compat.dataset_columns): same samples, fewer decodes."""

from act_goal_cvae_helpers import assert_same_samples, load_dataset, make_cfg
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_iris.compat import dataset_columns


def _items(ds, count_decodes) -> tuple[list[dict], int]:
    ds[0]  # warm: first access opens files
    count_decodes[0] = 0
    items = [ds[i] for i in (0, 5, 17, len(ds) - 1)]
    return items, count_decodes[0] // 4


def test_column_wise_reads_give_the_same_samples_with_a_third_of_the_decoding(
    tiny_dataset_root, count_decodes, monkeypatch
):
    ds = load_dataset(tiny_dataset_root, make_cfg())  # 9 observation frames, 15 actions: what training reads
    original = dataset_columns._original_query_hf_dataset()
    monkeypatch.setattr(DatasetReader, "_query_hf_dataset", original)
    before, decodes_before = _items(ds, count_decodes)
    assert dataset_columns.apply()
    assert DatasetReader._query_hf_dataset is dataset_columns._query_hf_dataset_by_column
    after, decodes_after = _items(ds, count_decodes)
    assert_same_samples(before, after)
    # 9 + 1 (goal) frames of the camera key, plus the item's own row; before: the image of every row read for the
    # state (9) and action (15) columns too.
    assert decodes_after <= 11 < 30 <= decodes_before, (decodes_before, decodes_after)


def test_the_fix_can_be_turned_off(monkeypatch):
    original = dataset_columns._original_query_hf_dataset()
    monkeypatch.setattr(DatasetReader, "_query_hf_dataset", original)
    monkeypatch.setenv(dataset_columns.DISABLE_ENV, "1")
    assert not dataset_columns.apply()
    assert DatasetReader._query_hf_dataset is original

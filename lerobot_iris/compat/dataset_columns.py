"""LeRobot 0.6.1 decodes every image of a row to read one of its numeric columns; read only the column asked for.

``DatasetReader._query_hf_dataset`` reads each key's frames as ``hf_dataset[key][indices]``. Under LeRobot's custom
format transform, ``datasets`` 4.x answers that by fetching the whole rows and then picking the column (its
``Column.__getitem__``: "the formatting transform may require all columns"), so a training sample of ACT-CVAE
(9 observation frames, 15 actions) decoded 34 PNG images where it needs 10. Here each key is read from a one-column
view of the same dataset (``select_columns``, which keeps the transform): the same tensors, about a third of the
decoding (``tests/policies/test_dataset_columns.py`` checks both). The frames of image keys are also kept decoded in
memory, up to a budget, so that each is decoded once per process rather than once per window
(:mod:`lerobot_iris.compat.decoded_frames`).

Applied when ``lerobot_iris`` is imported (LeRobot imports it on every CLI start), only where the installed LeRobot
has the method this replaces with the signature it expects; ``LEROBOT_IRIS_KEEP_LEROBOT_DATASET_READER=1`` leaves
LeRobot untouched.
"""

from __future__ import annotations

import inspect
import logging
import os

logger = logging.getLogger(__name__)

DISABLE_ENV = "LEROBOT_IRIS_KEEP_LEROBOT_DATASET_READER"


def _query_hf_dataset_by_column(self, query_indices: dict[str, list[int]]) -> dict:
    import torch

    from lerobot_iris.compat import decoded_frames

    image_keys = set(self._meta.image_keys)
    result: dict = {}
    for key, q_idx in query_indices.items():
        if key in self._meta.video_keys:
            continue
        relative = (
            q_idx if self._absolute_to_relative_idx is None else [self._absolute_to_relative_idx[i] for i in q_idx]
        )
        view = _column_view(self, key)
        if key in image_keys:  # and each image frame decoded once per process (see decoded_frames)
            decode = lambda rows, view=view, key=key: view[rows][key]  # noqa: E731
            result[key] = decoded_frames.read_frames(self, key, relative, decode)
        else:
            result[key] = torch.stack(view[relative][key])
    return result


def _column_view(reader, key: str):
    """A one-column view of the reader's dataset, made once per (dataset, key)."""
    views = reader.__dict__.setdefault("_iris_column_views", {})
    dataset = reader.hf_dataset
    cached = views.get(key)
    if cached is None or cached[0] is not dataset:
        cached = views[key] = (dataset, dataset.select_columns([key]))
    return cached[1]


_ORIGINAL: dict = {}


def _original_query_hf_dataset():
    """LeRobot's own method, as it was before :func:`apply` (for comparisons and for turning the fix off)."""
    from lerobot.datasets.dataset_reader import DatasetReader

    return _ORIGINAL.get("query", DatasetReader._query_hf_dataset)


def apply() -> bool:
    """Install the column-wise query on LeRobot's DatasetReader; True if installed (idempotent)."""
    if os.environ.get(DISABLE_ENV):
        return False
    try:
        from lerobot.datasets.dataset_reader import DatasetReader
    except ImportError:  # another LeRobot layout: nothing to fix here
        return False
    current = getattr(DatasetReader, "_query_hf_dataset", None)
    if current is _query_hf_dataset_by_column:
        return True
    if current is None or list(inspect.signature(current).parameters) != ["self", "query_indices"]:
        logger.debug("LeRobot's DatasetReader._query_hf_dataset is not the one this fix was written for; left alone")
        return False
    _ORIGINAL["query"] = current
    DatasetReader._query_hf_dataset = _query_hf_dataset_by_column
    if _pickles_by_default(DatasetReader):
        DatasetReader.__reduce_ex__ = _reduce_reader_with_the_fix
    else:
        logger.debug("LeRobot's DatasetReader pickles itself; DataLoader workers started by spawn run without the fix")
    return True


# lerobot-train starts its DataLoader workers with "spawn" (its `dataloader_multiprocessing_context` default): a fresh
# interpreter that unpickles the dataset and never imports this package, so the class patched above would be LeRobot's
# own there. A reader therefore pickles through `_unpickle_reader`, which applies the fix in the receiving process
# before the reader is rebuilt. (A forked worker inherits the patched class and needs none of this.)


def _pickles_by_default(cls) -> bool:
    return (
        cls.__reduce_ex__ in (object.__reduce_ex__, _reduce_reader_with_the_fix)
        and cls.__reduce__ is object.__reduce__
        and all("__getstate__" not in vars(base) for base in cls.__mro__[:-1])
    )


def _reduce_reader_with_the_fix(self, protocol):
    state = {key: value for key, value in vars(self).items() if not key.startswith("_iris_")}  # views, kept frames
    return _unpickle_reader, (type(self),), state


def _unpickle_reader(cls):
    apply()
    return cls.__new__(cls)

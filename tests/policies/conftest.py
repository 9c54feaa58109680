"""Fixtures for the policy tests (helpers in act_goal_cvae_helpers.py)."""

import datasets.features.image as hf_image
import pytest
from act_goal_cvae_helpers import make_tiny_dataset


@pytest.fixture(scope="session")
def tiny_dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_dataset") / "local_tiny"
    make_tiny_dataset(root)
    return root


@pytest.fixture
def count_decodes(monkeypatch):
    """A one-item list counting the images the ``datasets`` library decodes (reset it to 0 to start a count)."""
    calls = [0]
    original = hf_image.Image.decode_example

    def counted(self, *args, **kwargs):
        calls[0] += 1
        return original(self, *args, **kwargs)

    monkeypatch.setattr(hf_image.Image, "decode_example", counted)
    return calls

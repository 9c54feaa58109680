"""Fixtures for the policy tests (helpers in act_goal_cvae_helpers.py)."""

import pytest
from act_goal_cvae_helpers import make_tiny_dataset


@pytest.fixture(scope="session")
def tiny_dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_dataset") / "local_tiny"
    make_tiny_dataset(root)
    return root

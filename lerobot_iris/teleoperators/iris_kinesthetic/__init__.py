"""Kinesthetic (hand-guided) teaching of IRIS: ``IrisKinestheticConfig`` and ``IrisKinesthetic``."""

from lerobot_iris.teleoperators.iris_kinesthetic.config_iris_kinesthetic import IrisKinestheticConfig
from lerobot_iris.teleoperators.iris_kinesthetic.iris_kinesthetic import IrisKinesthetic

__all__ = ["IrisKinesthetic", "IrisKinestheticConfig"]

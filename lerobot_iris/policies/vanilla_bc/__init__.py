"""The vanilla behaviour-cloning baseline (``--policy.type=vanilla_bc``). Importing this package registers the type
and imports no model code."""

from lerobot_iris.policies.vanilla_bc.configuration_vanilla_bc import VanillaBcConfig

__all__ = ["VanillaBcConfig"]

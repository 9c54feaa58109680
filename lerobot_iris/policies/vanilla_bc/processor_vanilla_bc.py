"""Pre- and post-processors of the vanilla BC baseline: the ACT-CVAE policy's (same inputs, same normalisation)."""

from lerobot_iris.policies.act_goal_cvae.processor_act_goal_cvae import make_act_goal_cvae_pre_post_processors


def make_vanilla_bc_pre_post_processors(config, dataset_stats=None):
    return make_act_goal_cvae_pre_post_processors(config, dataset_stats)

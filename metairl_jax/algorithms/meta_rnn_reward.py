"""Meta-RNN conditioned on approximate rewards (the paper's future-work "Utilizing Past
Rewards"): Meta-RNN whose GRU also reads r̂_{t−1}, the current learned reward of the previous
transition (``MetaConfig.context_reward``: f, or the base reward g). Everything else is
Meta-RNN's: θ trained continuously across tasks by AIRL, φ by Reptile, evaluated on the
trial's last episode. In meta-training and at test time r̂ comes from the reward the AIRL
iteration starts with; the GRU can then tell tasks apart by how their transitions are
rewarded, not only by their dynamics (on PointMass the dynamics say nothing about v_g).
``MetaConfig.context_source="airl"`` takes r̂ instead from a separate single-task AIRL run on
the task's demos, frozen, so the input does not move while the GRU learns to read it
(``base.make_context_airl``)."""

from metairl_jax.algorithms.base import AlgorithmSpec, GlobalPolicy, make_adapt, meta_train

SPEC = AlgorithmSpec(
    "meta_rnn_reward",
    policy_kind="gru",
    policy=GlobalPolicy(continuous=True),
    context_reward=True,
)

__all__ = ["SPEC", "make_adapt", "meta_train"]

"""Meta-RNN (the paper's Algorithm 2): an RL²-style GRU policy on (s_t, a_{t−1}, d_{t−1}),
its hidden state carried across the episodes of a trial; θ trained continuously across tasks
by AIRL (β = 1), the reward φ by Reptile. Evaluated on the trial's last episode."""

from metairl_jax.algorithms.base import AlgorithmSpec, GlobalPolicy, make_adapt, meta_train

SPEC = AlgorithmSpec("meta_rnn", policy_kind="gru", policy=GlobalPolicy(continuous=True))

__all__ = ["SPEC", "make_adapt", "meta_train"]

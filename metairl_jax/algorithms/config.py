"""``MetaConfig``: meta-training and adaptation budgets, the options every algorithm reads, and
each algorithm's own option group, defined in that algorithm's file (static, frozen
dataclasses)."""

from __future__ import annotations

import dataclasses
from typing import Any

from metairl_jax.airl import AIRLConfig
from metairl_jax.algorithms.context import ContextOptions
from metairl_jax.algorithms.meta_airl import MetaAIRLOptions
from metairl_jax.algorithms.meta_attention import MetaAttentionOptions
from metairl_jax.algorithms.meta_rnn import MetaRNNOptions, RecurrentOptions
from metairl_jax.algorithms.meta_rnn_reward import MetaRNNRewardOptions
from metairl_jax.algorithms.pemirl import PEMIRLOptions
from metairl_jax.checks import positive

# The groups that one algorithm alone reads, named after it; ``airl`` (every IRL generator's
# AIRL config), ``recurrent`` and ``context`` are shared despite the first's name.
OWN_GROUPS = ("meta_airl", "meta_rnn", "meta_rnn_reward", "meta_attention", "pemirl")


def group_owner(group: str) -> str | None:
    """The algorithm that alone reads option group ``group`` (``meta.GROUP.*``): a built-in's
    own group, or a plug-in's (``extensions``, any name that is no field here); else None."""
    if group in OWN_GROUPS:
        return group
    return None if group in {f.name for f in dataclasses.fields(MetaConfig)} else group


@dataclasses.dataclass(frozen=True)
class MetaConfig:
    """Meta-training and adaptation budgets (the presets: metairl_jax/protocol/presets.py)."""

    airl: AIRLConfig = AIRLConfig()
    meta_iterations: int = 100
    inner_iterations: int = 10
    meta_batch: int = 1
    reward_step: float = 0.5  # α
    policy_step: float = 0.5  # β
    adapt_timesteps: int = 100_000
    eval_every: int = 5  # adaptation iterations between two points of the learning curve
    eval_episodes: int = 8
    # Test time only: decay the discriminator's rate linearly to 0 over the adaptation
    # iterations in which the reward learns (after Meta-AIRL's frozen phase); meta-training
    # keeps airl.disc_anneal_iterations. Overrides that field for the adaptation.
    adapt_disc_anneal: bool = False
    # A transferred observation normaliser keeps its meta-learned mean/var as a prior worth
    # this many AIRL batches of samples (its count is capped, not interpolated), so the task's
    # own data outweighs it after a few iterations (metairl_jax/reptile.py:transfer_stats).
    transfer_stats_batches: float = 1.0
    # The algorithms' own options, each group beside its algorithm: Meta-AIRL's policy and
    # frozen phase (meta_airl.py); Meta-RNN's own step and the contextual policies' trials and
    # normaliser (meta_rnn.py); Meta-RNN-reward's own step (meta_rnn_reward.py); what r̂ is for
    # the reward-conditioned ones (context.py); whether Meta-Attention reads r̂
    # (meta_attention.py); PEMIRL's encoder and weights (pemirl.py).
    meta_airl: MetaAIRLOptions = MetaAIRLOptions()
    meta_rnn: MetaRNNOptions = MetaRNNOptions()
    meta_rnn_reward: MetaRNNRewardOptions = MetaRNNRewardOptions()
    recurrent: RecurrentOptions = RecurrentOptions()
    context: ContextOptions = ContextOptions()
    meta_attention: MetaAttentionOptions = MetaAttentionOptions()
    pemirl: PEMIRLOptions = PEMIRLOptions()
    # A plug-in algorithm's own group (``AlgorithmSpec.options``) as ``--set meta.NAME.FIELD``
    # left it: (NAME, ((FIELD, value), ...)) pairs of plain values, so that a config holding
    # them hashes, saves and loads without the plug-in's module. ``options(spec)`` reads them.
    extensions: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    def options(self, spec):
        """``spec``'s option group: its defaults (``spec.options``, a frozen dataclass) with
        what this config set for it. The built-in algorithms' groups are fields of their own
        (``cfg.meta_airl``, ``cfg.pemirl``, ...)."""
        if spec.options is None:
            raise ValueError(f"algorithm {spec.name!r} has no option group (AlgorithmSpec.options)")
        items = dict(dict(self.extensions).get(spec.name, ()))
        return dataclasses.replace(spec.options, **items) if items else spec.options

    def with_options(self, spec, group) -> MetaConfig:
        """This config with ``group`` (an instance of ``spec.options``'s class) as ``spec``'s."""
        if not isinstance(group, type(spec.options)):
            raise TypeError(f"{spec.name}: options must be a {type(spec.options).__name__}")
        items = tuple((f.name, getattr(group, f.name)) for f in dataclasses.fields(group))
        rest = tuple(e for e in self.extensions if e[0] != spec.name)
        return dataclasses.replace(self, extensions=tuple(sorted((*rest, (spec.name, items)))))

    def with_groups_of(self, specs) -> MetaConfig:
        """This config with the option group of each of ``specs`` that has one written out in
        full (its defaults where nothing set it), so a run records what it ran with."""
        cfg = self
        for spec in specs:
            if spec.options is not None:
                cfg = cfg.with_options(spec, cfg.options(spec))
        return cfg

    def check_options(self, spec, label: str = "meta") -> None:
        """A plug-in's own group, by its ``check(label)`` where it has one."""
        if spec.options is not None and hasattr(spec.options, "check"):
            self.options(spec).check(f"{label}.{spec.name}")

    def check(self, recurrent: bool = False, label: str = "meta") -> None:
        """``recurrent``: a GRU algorithm runs (its trials are minibatched whole)."""
        for name in (
            "meta_iterations",
            "inner_iterations",
            "meta_batch",
            "adapt_timesteps",
            "eval_every",
            "eval_episodes",
        ):
            positive(f"{label}.{name}", getattr(self, name))
        self.airl.check(f"{label}.airl")
        for name in ("reward_step", "policy_step"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ValueError(f"{label}.{name}={v} must be in (0, 1]")
        self.meta_airl.check(f"{label}.meta_airl")
        self.meta_rnn.check(f"{label}.meta_rnn")
        self.meta_rnn_reward.check(f"{label}.meta_rnn_reward")
        self.recurrent.check(f"{label}.recurrent", minibatched=recurrent)
        self.context.check(f"{label}.context")
        self.meta_attention.check(f"{label}.meta_attention")
        self.pemirl.check(f"{label}.pemirl")

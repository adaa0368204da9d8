"""Presets, --set overrides and the configs' own checks (metairl_jax/protocol/config.py and
presets.py)."""

import dataclasses
import json

import pytest


def test_set_parses_booleans_in_any_case():
    from metairl_jax.protocol import apply_sets, preset

    cfg = preset("quick", "point_mass")
    for value, want in (("false", False), ("False", False), ("TRUE", True), ("true", True)):
        assert apply_sets(cfg, [f"reoptimize={value}"]).reoptimize is want


def test_set_none_unsets_an_optional_field_and_only_an_optional_one():
    from metairl_jax.protocol import ConfigError, apply_sets, preset

    cfg = preset("paper", "point_mass")
    assert cfg.meta.meta_rnn.reward_step == 0.5
    for unset in ("None", "none", "null"):  # Python's, and the spelling of JSON configs
        got = apply_sets(cfg, [f"meta.meta_rnn.reward_step={unset}"])
        assert got.meta.meta_rnn.reward_step is None
    with pytest.raises(ConfigError, match="expected an integer, got 'None'"):
        apply_sets(cfg, ["seeds=None"])
    quick = preset("quick", "point_mass")  # an optional field that is set: its error says so
    with pytest.raises(ConfigError, match="expected an integer or None, got 'four'"):
        apply_sets(quick, ["meta.pemirl.ppo_epochs=four"])
    assert apply_sets(quick, ["meta.pemirl.ppo_epochs=null"]).meta.pemirl.ppo_epochs is None


def _all_presets():
    from metairl_jax.protocol import PRESETS

    return [(name, env) for name, envs in PRESETS.items() for env in envs]


@pytest.mark.parametrize("name, env", _all_presets())
def test_every_preset_passes_its_checks_and_round_trips(name, env):
    from metairl_jax.algorithms import get, names
    from metairl_jax.protocol import from_dict, preset, to_dict

    cfg = preset(name, env)
    cfg.check(tuple(get(n) for n in names()))
    assert from_dict(json.loads(json.dumps(to_dict(cfg)))) == cfg


def test_each_config_checks_its_own_fields():
    from metairl_jax.airl import AIRLConfig
    from metairl_jax.algorithms import RecurrentOptions
    from metairl_jax.expert import ExpertConfig
    from metairl_jax.ppo import PPOConfig
    from metairl_jax.protocol import preset
    from metairl_jax.trpo import TRPOConfig

    with pytest.raises(ValueError, match=r"^expert\.ppo\.n_envs must be a positive integer"):
        PPOConfig(n_envs=0).check("expert")
    with pytest.raises(ValueError, match=r"^reopt\.restarts must be a positive integer"):
        ExpertConfig(restarts=0).check("reopt")
    with pytest.raises(ValueError, match=r"^meta\.airl\.optimizer='sgd': choose trpo or ppo"):
        AIRLConfig(optimizer="sgd").check()
    with pytest.raises(ValueError, match=r"^meta\.airl\.trpo\.max_kl=0\.0 must be positive"):
        AIRLConfig(optimizer="trpo", trpo=TRPOConfig(max_kl=0.0)).check()
    AIRLConfig(optimizer="ppo", trpo=TRPOConfig(max_kl=0.0)).check()  # unused by PPO
    meta = preset("quick", "point_mass").meta
    with pytest.raises(ValueError, match=r"^meta\.reward_step=0 must be in \(0, 1\]"):
        dataclasses.replace(meta, reward_step=0).check()
    odd = dataclasses.replace(meta, recurrent=RecurrentOptions(trials=5, minibatches=2))
    odd.check(recurrent=False)  # only a GRU algorithm minibatches whole trials
    with pytest.raises(ValueError, match="meta.recurrent.trials=5 is not divisible"):
        odd.check(recurrent=True)


def test_a_stored_config_of_an_earlier_version_loads_as_it_ran():
    """Fields added since a run was stored take the values the run had: shared demos, the
    last task's normaliser, and entropy_in_reward as the generator reward it meant; a config
    written today round-trips unchanged."""
    from metairl_jax.algorithms import RecurrentOptions
    from metairl_jax.protocol import from_dict, preset, to_dict

    now = preset("paper", "point_mass")
    d = to_dict(now)
    assert from_dict(d) == now and now.seed_demos and now.meta.recurrent.pooled_stats
    old = {k: v for k, v in d.items() if k != "seed_demos"}
    old["meta"] = {k: v for k, v in d["meta"].items() if k != "recurrent"}
    old["meta"].update(episodes_per_trial=3, rnn_trials=50, rnn_minibatches=5)
    airl = {k: v for k, v in d["meta"]["airl"].items() if k != "generator_reward"}
    old["meta"]["airl"] = {**airl, "entropy_in_reward": True}
    cfg = from_dict(old)
    assert not cfg.seed_demos and not cfg.meta.recurrent.pooled_stats
    assert cfg.meta.recurrent == RecurrentOptions(3, 50, 5, pooled_stats=False)
    assert cfg.meta.airl.generator_reward == "f_log_pi"


def test_the_options_that_moved_into_algorithm_groups_keep_their_old_names():
    """A config stored with the flat ``meta.*`` names of every ``RENAMED`` field, and the same
    names given to ``--set``, give the grouped config: each old name lands on its new field."""
    from metairl_jax.protocol import RENAMED, apply_sets, flat_fields, from_dict, preset, to_dict
    from metairl_jax.protocol.config import override

    base = preset("quick", "point_mass")
    flat = flat_fields(to_dict(base))
    values = {"policy": "random", "frozen_fraction": 0.5, "episodes_per_trial": 3, "trials": 6,
              "minibatches": 3, "pooled_stats": False, "reward": "g", "source": "airl",
              "airl_timesteps": 123, "reads_reward": True}  # fmt: skip
    expected = base
    for new in RENAMED.values():
        assert flat[new] != values[new.rsplit(".", 1)[1]], new  # each case changes a value
        expected = override(expected, new, str(values[new.rsplit(".", 1)[1]]))
    old = to_dict(base)
    for group in ("meta_airl", "recurrent", "context", "meta_attention"):
        del old["meta"][group]
    for name, new in RENAMED.items():
        old["meta"][name.split(".")[1]] = values[new.rsplit(".", 1)[1]]
    assert from_dict(old) == expected
    sets = [f"{name}={values[new.rsplit('.', 1)[1]]}" for name, new in RENAMED.items()]
    assert apply_sets(base, sets) == expected


def test_the_quick_generator_optimises_f_minus_log_pi_without_a_second_entropy_bonus():
    """The quick preset's choice on validation tasks (docs/protocol.md): f − log π, whose −log π
    is the entropy term, so PPO's bonus is off; the paper presets' TRPO keeps f."""
    from metairl_jax.protocol import preset

    for env in ("point_mass", "point_mass_friction"):
        airl = preset("quick", env).meta.airl
        assert (airl.generator_reward, airl.ppo.ent_coef) == ("f_log_pi", 0.0)
        assert preset("paper", env).meta.airl.generator_reward == "f"


def test_a_config_for_experts_only_needs_no_test_tasks_and_one_for_algorithms_does():
    """``ExperimentConfig.check(specs)``: no specs is an experts-only run (no adaptation, so no
    test tasks and no meta-batch bound); any spec needs them."""
    from metairl_jax.algorithms import get
    from metairl_jax.protocol import preset

    cfg = dataclasses.replace(preset("quick", "point_mass"), n_test_tasks=0)
    cfg.check()
    with pytest.raises(ValueError, match="test tasks"):
        cfg.check((get("airl"),))


def test_from_dict_refuses_a_dict_that_is_no_config():
    """A run folder's whole config.json (``{"config": ...}``) is no config: one ConfigError,
    not the default config."""
    from metairl_jax.protocol import ConfigError, from_dict, preset, to_dict

    wrapped = {"algos": ["airl"], "config": to_dict(preset("quick", "point_mass"))}
    with pytest.raises(ConfigError, match="under 'config'"):
        from_dict(wrapped)
    assert from_dict(wrapped["config"]) == preset("quick", "point_mass")


def test_pemirl_alone_takes_4_ppo_epochs_in_the_quick_preset():
    """PEMIRL's quick-preset generator runs 4 PPO epochs, its validation choice against the shared
    10 (docs/algorithms/pemirl.md); every other algorithm keeps 10, and the paper presets' PEMIRL
    (TRPO, whose value fit reads the same epochs) keeps meta.airl's. A run stored before the field
    existed loads as it ran: with the shared epochs."""
    from metairl_jax.algorithms.pemirl import airl_config
    from metairl_jax.protocol import from_dict, preset, to_dict

    for env in ("point_mass", "point_mass_friction"):
        meta = preset("quick", env).meta
        assert meta.airl.ppo.update_epochs == 10 and meta.pemirl.ppo_epochs == 4
        assert airl_config(meta.airl, meta.pemirl).ppo.update_epochs == 4
        assert preset("paper", env).meta.pemirl.ppo_epochs is None
    d = to_dict(preset("quick", "point_mass"))
    del d["meta"]["pemirl"]["ppo_epochs"]
    assert from_dict(d).meta.pemirl.ppo_epochs is None

"""Hyperparameter options on validation tasks: one run folder per option, one table.

    python benchmarks/validate.py --env point_mass --preset quick --experts runs/val-base-pm \\
        --out docs/reports/data/validation/quick_point_mass [--options NAME ...] [--seeds 5]

Every option is an ``experiments.run`` on ``--split validation`` (the tasks no reported number
is on: docs/protocol.md) with the experts of ``--experts`` (one set of demos for all options),
``--set`` items of its own and the algorithms it concerns. Test-time options (Meta-AIRL's
frozen fraction) adapt from the ``base`` option's meta-training (``--meta-from``), so they
differ in nothing else. Each finished folder is skipped on a rerun, so a cut sweep continues.
Options run one after the other, or ``--jobs N`` at a time as processes side by side on one
card (timings: docs/design.md, "Validation sweeps on a card").

The table (``OUT/table.md``, and one JSON line per option × algorithm × k in
``OUT/table.jsonl``) gives each option's normalised score at k = 1 and the largest k: mean ±
std over seeds, IQM [95 % stratified-bootstrap interval], the paired IQM difference to the
preset's run on the same seeds, tasks and demos (bold: its interval excludes 0), and the
reoptimised loss at k = 1 where the run has it. The rule the docs apply (docs/protocol.md),
printed after the table for each option (``benchmarks/validation_rule.py``): the preset keeps
its value unless an option's paired interval at k = 1 is decidedly above for one of the
algorithms it concerns and decidedly below for none, and it fails no more runs than its
reference at any k.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from experiments.claims import has_theta_fixed, zero_shot_score  # noqa: E402
from experiments.report import FAILED_SCORE  # noqa: E402
from experiments.rundir import RunDir  # noqa: E402

REWARD_ALGOS = ("airl", "policy_meta_airl")
# the paper's four, which every option of the PPO generator concerns
PAPER_ALGOS = ("airl", "meta_airl", "policy_meta_airl", "meta_rnn")
# the three beyond the paper, which took the quick preset's PPO choices from the four
EXT_ALGOS = ("meta_rnn_reward", "meta_attention", "pemirl")
POLL_S = 5.0  # seconds between looks at the running options
# A process that could not create the device (the card still full for a moment after other
# processes ended: docs/design.md, "Validation sweeps on a card") is started again this many
# times, START_WAIT_S apart; DEVICE_START_FAILURES are the lines of its log that say so.
START_RETRIES = 2
START_WAIT_S = 30.0
DEVICE_START_FAILURES = ("Failed to create stream executor", "Unable to initialize backend")
MEM_FRACTION = "XLA_PYTHON_CLIENT_MEM_FRACTION"
# What every option starts from: the generator the sweep's reference runs (base, previous)
# had, f with PPO's entropy bonus, before the quick preset took f − log π from this sweep. An
# option's own --set items come after, so the generator options still set theirs. At the
# paper and gpu presets it changes nothing (docs/protocol.md, "Chosen (quick preset, CPU)").
SWEEP_BASE = ("meta.airl.generator_reward=f", "meta.airl.ppo.ent_coef=0.01")

# PEMIRL's encoder as it was before its options below were run: no discriminator term
PEMIRL_BEFORE = ("meta.pemirl.disc_weight=0.0",)
# The contextual options' φ step as they ran: the shared meta.reward_step, Meta-RNN-reward's
# own step unset (Meta-Attention reads no such field)
_SHARED_CONTEXT_STEP = "meta.meta_rnn_reward.reward_step=None"
# The ext_* options' PEMIRL as it ran: the shared PPO epochs, before its own 4 (pemirl_epochs_4)
_EXT_SHARED = "meta.pemirl.ppo_epochs=None"

# name: (group, algorithms, --set items, test-time only). Lineage values cited in
# docs/protocol.md's table; "base" is the preset as it stands.
OPTIONS = {
    # the defaults before Meta-AIRL's frozen half and Meta-RNN's pooled normaliser
    "previous": (
        "",
        PAPER_ALGOS,
        ("meta.meta_airl.frozen_fraction=0.25", "meta.recurrent.pooled_stats=false"),
        False,
    ),
    # the lineage's frozen half and the pooled normaliser, for the two algorithms they touch
    # ("previous" holds AIRL's and PolicyMetaAIRL's: nothing of theirs changed)
    "base": (
        "",
        ("meta_airl", "meta_rnn"),
        ("meta.meta_airl.frozen_fraction=0.5", "meta.recurrent.pooled_stats=true"),
        False,
    ),
    "reward_s_next": (
        "reward inputs",
        REWARD_ALGOS,
        ("meta.airl.use_action=false", "meta.airl.use_next_state=true"),
        False,
    ),
    "generator_g": ("generator reward", REWARD_ALGOS, ("meta.airl.generator_reward=g",), False),
    "shaping_one": ("shaping γ", REWARD_ALGOS, ("meta.airl.shaping_gamma=one",), False),
    "disc_lineage": (
        "discriminator batch, lr",
        REWARD_ALGOS,
        ("meta.airl.disc_batch=32", "meta.airl.disc_lr=0.001"),
        False,
    ),
    # inverse_rl's fusion buffer of 100 paths (models/airl_state.py:39): 100 episodes
    "replay": ("discriminator replay", REWARD_ALGOS, ("meta.airl.disc_replay=EPISODES100",), False),
    "frozen_0.9": (
        "frozen fraction",
        ("meta_airl",),
        ("meta.meta_airl.frozen_fraction=0.9",),
        True,
    ),
    "reward_s": ("reward inputs", REWARD_ALGOS, ("meta.airl.use_action=false",), False),
    "generator_f_log_pi": (
        "generator reward",
        REWARD_ALGOS,
        ("meta.airl.generator_reward=f_log_pi", "meta.airl.ppo.ent_coef=0.0"),
        False,
    ),
    # the same for the two algorithms that share the setting in a run (compared with "base")
    "generator_f_log_pi_meta": (
        "generator reward",
        ("meta_airl", "meta_rnn"),
        (
            "meta.airl.generator_reward=f_log_pi",
            "meta.airl.ppo.ent_coef=0.0",
            "meta.meta_airl.frozen_fraction=0.5",
        ),
        False,
    ),
    # The hyperparameters the lineage does not fix ("open" in docs/protocol.md). Every option
    # keeps base's frozen fraction, so that Meta-AIRL is paired with base and AIRL and
    # PolicyMetaAIRL with previous (the fraction touches only Meta-AIRL).
    # rllab's GaussianMLPPolicy starts at std 1 (init_std=1.0): log std 0
    "init_log_std_0": (
        "initial log std",
        PAPER_ALGOS,
        ("meta.airl.init_log_std=0.0", "meta.meta_airl.frozen_fraction=0.5"),
        False,
    ),
    # a transferred normaliser counted as ten batches: the meta-learned statistics weigh more
    "transfer_stats_10": (
        "normaliser transfer",
        ("meta_airl", "policy_meta_airl", "meta_rnn"),
        ("meta.transfer_stats_batches=10", "meta.meta_airl.frozen_fraction=0.5"),
        False,
    ),
    # the generator's learning rate (PPO's at the quick preset, TRPO's value fit at the paper's)
    "generator_lr_1e-3": (
        "generator lr",
        PAPER_ALGOS,
        ("meta.airl.ppo.lr=0.001", "meta.meta_airl.frozen_fraction=0.5"),
        False,
    ),
    # Meta-RNN's Reptile step for φ, the paper preset's 0.1 (the quick preset has 0.5)
    "meta_rnn_step_0.1": (
        "Meta-RNN reward step",
        ("meta_rnn",),
        ("meta.reward_step=0.1", "meta.policy_step=0.1"),
        False,
    ),
    # PEMIRL's choices (metairl_jax/algorithms/pemirl.py), each against the preset's PEMIRL
    # PEMIRL before this sweep (PEMIRL_BEFORE): its options are each one change from it
    "pemirl": ("", ("pemirl",), PEMIRL_BEFORE, False),
    "pemirl_reward_airl": (
        "PEMIRL reward inputs",
        ("pemirl",),
        (*PEMIRL_BEFORE, "meta.pemirl.reward_inputs=airl"),
        False,
    ),
    "pemirl_disc_1": (
        "PEMIRL discriminator into q",
        ("pemirl",),
        ("meta.pemirl.disc_weight=1.0",),
        False,
    ),
    "pemirl_info_demo": (
        "PEMIRL information term",
        ("pemirl",),
        (*PEMIRL_BEFORE, "meta.pemirl.info_target=demo"),
        False,
    ),
    # the quick preset's generator (and the public code's entropy_weight=1.0,
    # scripts/maze_wall_meta_irl.py:28): f − log π, against f + entropy bonus 0.01 (the sweep's
    # and, chosen here, PEMIRL's own default)
    "pemirl_f_log_pi": (
        "PEMIRL generator reward",
        ("pemirl",),
        (*PEMIRL_BEFORE, "meta.pemirl.generator_reward=f_log_pi", "meta.pemirl.entropy_bonus=0.0"),
        False,
    ),
    # PEMIRL as its preset stands, the reference of the two options below; at the paper
    # preset its meta-training loss grows with every meta-iteration (docs/algorithms/pemirl.md)
    "pemirl_preset": ("", ("pemirl",), (), False),
    # r(s, s', m): PointMass observes only the position, so s' gives the action-free reward the
    # velocity (the fidelity issue's g(s, s') for PointMass); it did not stop the drift
    "pemirl_reward_s_next": (
        "PEMIRL reward inputs (paper preset)",
        ("pemirl",),
        (
            "meta.pemirl.reward_inputs=airl",
            "meta.airl.use_action=false",
            "meta.airl.use_next_state=true",
        ),
        False,
    ),
    # the generator on g(s, m) alone, without the shaping (population-irl's g + entropy bonus,
    # pirl/irl/airl.py)
    "pemirl_generator_g": (
        "PEMIRL generator reward (paper preset)",
        ("pemirl",),
        ("meta.pemirl.generator_reward=g",),
        False,
    ),
    # g(s, a, m), the inputs of the other algorithms' rewards: a reward that sees the action can
    # charge for it (the quick preset rejected it, with the discriminator kept out of q)
    "pemirl_reward_sa": (
        "PEMIRL reward inputs (paper preset)",
        ("pemirl",),
        ("meta.pemirl.reward_inputs=airl",),
        False,
    ),
    # f alone, as the paper preset's TRPO generator of the other algorithms (rllab's TRPO has no
    # entropy term), against f with the bonus of 0.01 chosen on the quick preset's PPO
    "pemirl_entropy_0": (
        "PEMIRL generator reward (paper preset)",
        ("pemirl",),
        ("meta.pemirl.entropy_bonus=0.0",),
        False,
    ),
    # Meta-RNN as the paper preset stood before these two options (the shared step 0.1 for φ,
    # the pooled normaliser), their reference: the step had been chosen on test tasks, the
    # normaliser by design. The preset now has its own step 0.5 (meta.meta_rnn.reward_step).
    "meta_rnn_preset": ("", ("meta_rnn",), ("meta.meta_rnn.reward_step=None",), False),
    "meta_rnn_step_0.5": (
        "Meta-RNN reward step (paper preset)",
        ("meta_rnn",),
        ("meta.meta_rnn.reward_step=0.5",),
        False,
    ),
    # the last task's statistics, as Meta-RNN ran before the pooled normaliser
    "meta_rnn_pooled_off": (
        "Meta-RNN normaliser (paper preset)",
        ("meta_rnn",),
        ("meta.meta_rnn.reward_step=None", "meta.recurrent.pooled_stats=false"),
        False,
    ),
    # the same at Meta-RNN's own step 0.5, which the preset took from the option above
    "meta_rnn_pooled_off_step_0.5": (
        "Meta-RNN normaliser (paper preset)",
        ("meta_rnn",),
        ("meta.meta_rnn.reward_step=0.5", "meta.recurrent.pooled_stats=false"),
        False,
    ),
    # the two other contextual policies at the shared step for φ (θ moves with β = 1), as the
    # presets stood before Meta-RNN-reward took its own 0.5 on Friction from these options, and
    # at the other of the two steps Meta-RNN's validation compared: the paper presets share
    # 0.1, the quick preset 0.5, so each preset runs the step it lacks
    "context_preset": ("", ("meta_rnn_reward", "meta_attention"), (_SHARED_CONTEXT_STEP,), False),
    "context_step_0.5": (
        "Contextual policies' reward step",
        ("meta_rnn_reward", "meta_attention"),
        ("meta.reward_step=0.5", _SHARED_CONTEXT_STEP),
        False,
    ),
    "context_step_0.1": (
        "Contextual policies' reward step",
        ("meta_rnn_reward", "meta_attention"),
        ("meta.reward_step=0.1", _SHARED_CONTEXT_STEP),
        False,
    ),
    # the quick preset's PPO value clipping per algorithm (fidelity.md, "Value clipping of the
    # quick preset's PPO generator", measured it on test tasks only), against the preset's run
    "clip_preset": ("", PAPER_ALGOS, (), False),
    "clip_value_off": (
        "PPO generator's value clipping (quick preset)",
        PAPER_ALGOS,
        ("meta.airl.ppo.clip_value=false",),
        False,
    ),
    # the generator's PPO epochs and minibatches (quick preset), against the preset's run:
    # stable-baselines3's n_epochs=10 (also ppo.py's default), purejaxrl's NUM_MINIBATCHES=4
    # (purejaxrl/ppo.py:283). The contextual policies minibatch whole trials
    # (meta.recurrent.minibatches), so Meta-RNN is left out of the minibatch option.
    "ppo_preset": ("", PAPER_ALGOS, (), False),
    "ppo_epochs_10": (
        "PPO generator's epochs (quick preset)",
        PAPER_ALGOS,
        ("meta.airl.ppo.update_epochs=10",),
        False,
    ),
    "ppo_minibatches_4": (
        "PPO generator's minibatches (quick preset)",
        ("airl", "meta_airl", "policy_meta_airl"),
        ("meta.airl.ppo.num_minibatches=4",),
        False,
    ),
    # the contextual policies' trial: 4 episodes in half as many trials (the same batch; the
    # paper defines a trial as "a series of episodes" without a number), and 4 minibatches of
    # whole trials for the recurrent PPO (the quick preset's 1 is for the CPU's BPTT cost)
    "rnn_trial_4": (
        "Meta-RNN's episodes per trial (quick preset)",
        ("meta_rnn",),
        ("meta.recurrent.episodes_per_trial=4", "meta.recurrent.trials=8"),
        False,
    ),
    "rnn_minibatches_4": (
        "Meta-RNN's minibatches (quick preset)",
        ("meta_rnn",),
        ("meta.recurrent.minibatches=4",),
        False,
    ),
    # the three quick-preset options that passed the rule one at a time on the preset's own
    # generator (validate.py --from-preset), together, against the preset's run
    "quick_joint": (
        "Quick preset's generator PPO, three choices together",
        PAPER_ALGOS,
        (
            "meta.airl.ppo.update_epochs=10",
            "meta.recurrent.minibatches=4",
            "meta.airl.ppo.clip_value=false",
        ),
        False,
    ),
    # the two of them that pass the whole rule (benchmarks/validation_rule.py), together:
    # the unclipped value fails more validation runs than the preset
    "quick_two": (
        "Quick preset's generator PPO, the two choices that pass the rule, together",
        PAPER_ALGOS,
        ("meta.airl.ppo.update_epochs=10", "meta.recurrent.minibatches=4"),
        False,
    ),
    # the rule's next step for options that pass alone: the smaller gain (4 recurrent
    # minibatches) retested on top of the larger one taken (10 epochs)
    "rnn_minibatches_4_on_epochs_10": (
        "recurrent PPO minibatches, on the generator's 10 epochs",
        ("meta_rnn",),
        ("meta.airl.ppo.update_epochs=10", "meta.recurrent.minibatches=4"),
        False,
    ),
    # the quick preset's PPO choices above, made on the paper's four, checked on the three
    # algorithms beyond them: each choice undone alone, against the preset's run as it stood
    # then, PEMIRL at the shared epochs (_EXT_SHARED)
    "ext_preset": ("", EXT_ALGOS, (_EXT_SHARED,), False),
    "ext_epochs_4": (
        "PPO generator's epochs (quick preset, beyond the paper)",
        EXT_ALGOS,
        ("meta.airl.ppo.update_epochs=4", _EXT_SHARED),
        False,
    ),
    "ext_clip_value_off": (
        "PPO generator's value clipping (quick preset, beyond the paper)",
        EXT_ALGOS,
        ("meta.airl.ppo.clip_value=false", _EXT_SHARED),
        False,
    ),
    "ext_rnn_minibatches_4": (
        "recurrent PPO minibatches (quick preset, beyond the paper)",
        ("meta_rnn_reward", "meta_attention"),
        ("meta.recurrent.minibatches=4", _EXT_SHARED),
        False,
    ),
    # the 4 epochs above for PEMIRL alone (they split the three), which the preset took
    "pemirl_epochs_4": (
        "PEMIRL's own PPO epochs (quick preset)",
        ("pemirl",),
        ("meta.pemirl.ppo_epochs=4",),
        False,
    ),
}
# options compared with another option rather than with base or previous
REFERENCES = {
    "ext_epochs_4": "ext_preset",
    "ext_clip_value_off": "ext_preset",
    "ext_rnn_minibatches_4": "ext_preset",
    "pemirl_epochs_4": "ext_preset",
    "rnn_trial_4": "ppo_preset",
    "quick_joint": "ppo_preset",
    "quick_two": "ppo_preset",
    "rnn_minibatches_4_on_epochs_10": "ppo_epochs_10",
    "rnn_minibatches_4": "ppo_preset",
    "ppo_epochs_10": "ppo_preset",
    "ppo_minibatches_4": "ppo_preset",
    "clip_value_off": "clip_preset",
    "context_step_0.1": "context_preset",
    "context_step_0.5": "context_preset",
    "meta_rnn_pooled_off_step_0.5": "meta_rnn_step_0.5",
    "meta_rnn_step_0.5": "meta_rnn_preset",
    "meta_rnn_pooled_off": "meta_rnn_preset",
    "pemirl_reward_sa": "pemirl_preset",
    "pemirl_entropy_0": "pemirl_preset",
    "pemirl_reward_s_next": "pemirl_preset",
    "pemirl_generator_g": "pemirl_preset",
    "pemirl_reward_airl": "pemirl",
    "pemirl_disc_1": "pemirl",
    "pemirl_info_demo": "pemirl",
    "pemirl_f_log_pi": "pemirl",
}


def _command(args, name: str, out: Path) -> list[str] | None:
    """The option's ``experiments.run`` command; None where its folder is finished."""
    group, _, sets, test_time = OPTIONS[name]
    algos = _algos(args, name)
    folder = out / name
    done = set(RunDir(folder).finished_algos())  # written one algorithm at a time
    if set(algos) <= done:
        print(f"{name}: done before, kept", flush=True)
        return None
    if done or (folder / "checkpoints").is_dir():  # cut or failed part way: keep what it has
        print(f"{name}: resumed ({', '.join(sorted(done)) or 'no algorithm'} done)", flush=True)
        return [sys.executable, "-m", "experiments.run", "--resume", str(folder)]
    cmd = [
        sys.executable, "-m", "experiments.run", "--algo", ",".join(algos),
        "--env", args.env, "--preset", args.preset, "--split", "validation",
        "--val-tasks", str(args.val_tasks), "--seeds", str(args.seeds),
        "--experts", args.experts, "--out", str(folder), "--overwrite",
    ]  # fmt: skip
    if test_time:
        cmd += ["--meta-from", str(out / "base")]
    from metairl_jax.envs import make

    episodes100 = str(100 * make(args.env).episode_length)
    for item in (*(() if args.from_preset else SWEEP_BASE), *args.set, *sets):
        cmd += ["--set", item.replace("EPISODES100", episodes100)]
    print(f"{name}: {' '.join(cmd[1:])}", flush=True)
    return cmd


def _algos(args, name: str) -> tuple[str, ...]:
    """The option's algorithms that this sweep runs: all of them, or those of ``--algos`` (a
    second sweep into another folder can then run the rest side by side on the same card)."""
    algos = OPTIONS[name][1]
    return tuple(a for a in algos if a in args.algos) if args.algos else algos


def _run_all(args, names: list[str], out: Path) -> list[str]:
    """Every option's run, ``args.jobs`` processes at a time; the names that failed. Side by
    side on one card, each process allocates only what it uses, up to its share of the card:
    JAX otherwise takes 75 % of the card's memory at start and the second process fails, and
    without the share each sizes its adaptation for the whole card and runs out of memory
    (docs/design.md, "Validation sweeps on a card"). Test-time options adapt from ``base``'s
    meta-training, so it runs first."""
    env = dict(os.environ)
    if args.jobs > 1:
        env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
        # each process's share is its allocator's limit, which also sizes its adaptation
        # groups (metairl_jax/parallel.py: run_group); without it each counts the whole card.
        # --card-share wins; else the share of whoever started the sweeps, else 0.9 / --jobs.
        share, before = args.card_share, env.get(MEM_FRACTION)
        if share is None:
            env.setdefault(MEM_FRACTION, f"{0.9 / args.jobs:.3f}")
        else:
            if before is not None and before != f"{share:.3f}":
                print(f"--card-share {share} replaces {MEM_FRACTION}={before}", flush=True)
            env[MEM_FRACTION] = f"{share:.3f}"
    first = [n for n in names if n == "base" and any(OPTIONS[m][3] for m in names)]
    failed, tries = [], dict.fromkeys(names, 0)
    for batch in (first, [n for n in names if n not in first]):
        running: dict[str, subprocess.Popen] = {}
        todo = list(batch)
        not_before = dict.fromkeys(batch, 0.0)
        while todo or running:
            ready = [n for n in todo if not_before[n] <= time.monotonic()]
            while ready and len(running) < args.jobs:
                name = ready.pop(0)
                todo.remove(name)
                cmd = _command(args, name, out)
                if cmd is not None:  # the child keeps its own copy of the log's descriptor
                    with open(out / f"{name}.log", "a" if tries[name] else "w") as log:
                        running[name] = subprocess.Popen(
                            cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env
                        )
            for name, proc in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                if proc.returncode == 0:
                    continue
                if _no_device(out / f"{name}.log") and tries[name] < START_RETRIES:
                    tries[name] += 1
                    todo.append(name)
                    not_before[name] = time.monotonic() + START_WAIT_S
                    print(
                        f"{name}: could not create the device; starting it again in "
                        f"{START_WAIT_S:.0f} s ({tries[name]} of {START_RETRIES})",
                        flush=True,
                    )
                else:
                    failed.append(name)
                    print(f"{name}: failed, see {out / (name + '.log')}", flush=True)
            if running or todo:
                time.sleep(POLL_S)
    return failed


def _no_device(log: Path) -> bool:
    """Whether the run's last start ended before it had a device (``DEVICE_START_FAILURES``)."""
    text = log.read_text(errors="replace") if log.exists() else ""
    return any(line in text.rsplit("\n[", 1)[-1] for line in DEVICE_START_FAILURES)


def _cells(summary: dict, k: int) -> dict:
    e = summary.get(str(k), {})
    out = {}
    if "score" in e:
        out["score"] = e["score"]
    if "score_iqm" in e:
        out["iqm"] = e["score_iqm"]
    if "reopt_loss" in e:
        out["reopt_loss"] = e["reopt_loss"]
    return out


def _reference(out: Path, algo: str) -> dict | None:
    """The run an option of ``algo`` is compared with: ``base`` where it ran ``algo``, else
    ``previous`` (the algorithms whose defaults did not move)."""
    for name in ("base", "previous"):
        path = out / name / "results.json"
        if path.exists():
            res = json.loads(path.read_text())
            if algo in res["algos"]:
                return res
    return None


def _paired(rows: list, ref: dict | None, algo: str, k: int, field: str = "score") -> dict | None:
    """The option against its reference on the same seeds, tasks and demos: the paired IQM
    difference of ``field`` (the score, or ``zero_shot_score``: the θ-fixed reading) with its
    95 % interval (experiments/stats.py)."""
    from experiments.claims import reading_matrix
    from experiments.stats import paired_comparison

    if ref is None:
        return None
    mine = reading_matrix(rows, algo, k, field)
    theirs = reading_matrix(ref["rows"], algo, k, field)
    if mine is None or theirs is None or mine.shape != theirs.shape:
        return None
    return paired_comparison(mine, theirs)


def reference_run(out: Path, name: str, algo: str) -> dict | None:
    """The finished run (results.json) option ``name``'s ``algo`` is compared with; None for
    ``previous`` and where the reference has not run."""
    if name == "previous":
        return None
    if name == "base":  # the moved defaults against the ones before
        path = out / "previous" / "results.json"
    elif name in REFERENCES:
        path = out / REFERENCES[name] / "results.json"
    else:
        return _reference(out, algo)
    return json.loads(path.read_text()) if path.exists() else None


def table(out: Path, names) -> list[dict]:
    """One record per option × algorithm × k (k = 1 and the largest) of the finished runs,
    with the paired difference to the reference run (``_reference``) for the other options."""
    from experiments.hosts import config_differences

    recs = []
    for name in names:
        path = out / name / "results.json"
        if not path.exists():
            continue
        res = json.loads(path.read_text())
        shots = res["config"]["shots"]
        for algo in res["algos"]:
            ref = reference_run(out, name, algo)
            # an option that resolves to its reference's config measured nothing (e.g. a step
            # that is already the preset's value on this preset)
            same = ref is not None and not config_differences(ref["config"], res["config"])
            for k in sorted({shots[0], shots[-1]}):
                rec = {"option": name, "group": OPTIONS[name][0], "algo": algo, "k": k}
                if same:
                    rec["same_config"] = True
                rec.update(_cells(res["summary"][algo], k))
                rec["vs_reference"] = _paired(res["rows"], ref, algo, k)
                if has_theta_fixed(algo):
                    rec["theta_fixed"] = _theta_fixed(res["rows"], algo, k)
                    rec["theta_fixed_vs_reference"] = _paired(
                        res["rows"], ref, algo, k, "zero_shot_score"
                    )
                reopt = [
                    r["reopt_loss"] < r["zero_action_loss"]
                    for r in res["rows"]
                    if r["algo"] == algo and r["k"] == k and r.get("reopt_loss") is not None
                ]
                if reopt:  # Table 1's question: does the learned reward beat the zero action?
                    rec["reopt_below_zero_action"] = [sum(reopt), len(reopt)]
                recs.append(rec)
    return recs


def _theta_fixed(rows: list, algo: str, k: int) -> dict:
    """A contextual policy's θ-fixed score (before any gradient step on the task), mean ± std
    over seeds of the task mean, from rows (derived from ``zero_shot_loss`` where older rows
    lack ``zero_shot_score``)."""
    import numpy as np

    from experiments.stats import sample_std

    sel = [r for r in rows if r["algo"] == algo and r["k"] == k]
    seeds = sorted({r["seed"] for r in sel})
    per_seed = np.array([
        np.mean([r.get("zero_shot_score", zero_shot_score(r)) for r in sel if r["seed"] == s])
        for s in seeds
    ])  # fmt: skip
    return {"mean": float(per_seed.mean()), "std": sample_std(per_seed)}


def _fmt(rec: dict) -> str:
    s, i = rec.get("score"), rec.get("iqm")
    score = "—" if s is None else f"{s['mean']:.3f} ± {s['std']:.3f}"
    t = rec.get("theta_fixed")
    if t is not None:
        score += f" (θ fixed {t['mean']:.3f} ± {t['std']:.3f})"
    iqm = "—" if i is None else f"{i['iqm']:.3f} [{i['low']:.3f}, {i['high']:.3f}]"
    r = rec.get("reopt_loss")
    reopt = "—" if r is None else f"{r['mean']:.1f} ± {r['std']:.1f}"
    below = rec.get("reopt_below_zero_action")
    if below is not None:
        reopt += f" ({below[0]}/{below[1]} below the zero action)"
    vs = _diff(rec.get("vs_reference"))
    t = rec.get("theta_fixed_vs_reference")
    if t is not None:
        vs += f" (θ fixed {_diff(t)})"
    if rec.get("same_config"):  # a repeat: on a card without --deterministic, its Δ is noise
        vs = f"{vs} (a repeat of its reference: nothing was varied)"
    return f"{score} | {iqm} | {vs} | {reopt}"


def _diff(c: dict | None) -> str:
    if c is None:
        return "—"
    vs = f"{c['iqm_diff']:+.3f} [{c['diff_low']:+.3f}, {c['diff_high']:+.3f}]"
    return f"**{vs}**" if c["decided"] else vs


def write_table(out: Path, recs: list[dict], header: str) -> str:
    lines = [
        header,
        "",
        "| option | algorithm | k | score mean ± std (contextual: θ fixed too) | "
        "score IQM [95 % interval] | IQM Δ vs the preset [paired 95 % interval] "
        "(contextual: θ fixed too) | "
        "reoptimised loss |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        lines.append(f"| {r['option']} | {r['algo']} | {r['k']} | {_fmt(r)} |")
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    with open(out / "table.jsonl", "w") as f:
        for r in recs:
            f.write(json.dumps(r) + "\n")
    return text


# The rule of docs/protocol.md on a sweep's finished runs (benchmarks/validation_rule.py's
# docstring says its two parts); main prints its verdicts after the table.


def failed_by_k(rows: list, algo: str, threshold: float = FAILED_SCORE) -> dict[int, int]:
    """``{k: number of algo's rows at k whose fine-tuned score is below threshold}``, every k
    of the rows present (0 where none failed)."""
    out: dict[int, int] = {}
    for r in rows:
        if r["algo"] == algo and r.get("score") is not None:
            out[r["k"]] = out.get(r["k"], 0) + (r["score"] < threshold)
    return out


def iqm_part(recs: list[dict]) -> tuple[bool, list[str]]:
    """Part 1 on one option's table records: (passes, the decided readings at k = 1)."""
    k1 = min(r["k"] for r in recs)
    above, below, decided = False, False, []
    for r in recs:
        if r["k"] != k1:
            continue
        readings = (("", r.get("vs_reference")), (" θ fixed", r.get("theta_fixed_vs_reference")))
        for reading, c in readings:
            if c is None or not c["decided"]:
                continue
            above |= c["iqm_diff"] > 0
            below |= c["iqm_diff"] < 0
            decided.append(f"{r['algo']}{reading} {c['iqm_diff']:+.3f}")
    return above and not below, decided


def failure_part(out: Path, name: str, res: dict) -> list[str]:
    """Part 2: each algorithm × k where the option fails more runs than its reference, as
    ``"algo k=K: n vs m"`` (empty: the part holds)."""
    worse = []
    for algo in res["algos"]:
        ref = reference_run(out, name, algo)
        if ref is None:
            continue
        mine, theirs = failed_by_k(res["rows"], algo), failed_by_k(ref["rows"], algo)
        for k in sorted(mine):
            if mine[k] > theirs.get(k, 0):
                worse.append(f"{algo} k={k}: {mine[k]} vs {theirs.get(k, 0)}")
    return worse


def verdicts(out: Path, recs: list[dict] | None = None) -> list[dict]:
    """One verdict per option of the sweep folder ``out`` that is compared with a reference:
    ``{"option", "iqm_passes", "decided", "worse_failures", "passes"}``. ``recs``: the sweep's
    table (``table``) where the caller has it, else built from every finished option
    in ``out``."""
    if recs is None:
        recs = table(out, [p.parent.name for p in sorted(out.glob("*/results.json"))])
    names = list(dict.fromkeys(r["option"] for r in recs))
    # the preset's own runs, there only to be compared with
    only_references = {"previous", *REFERENCES.values()} - set(REFERENCES)
    found = []
    for name in names:
        mine = [r for r in recs if r["option"] == name]
        if name in only_references or not mine or all(r["vs_reference"] is None for r in mine):
            continue
        if any(r.get("same_config") for r in mine):  # a repeat varied nothing
            continue
        res = json.loads((out / name / "results.json").read_text())
        iqm, decided = iqm_part(mine)
        worse = failure_part(out, name, res)
        found.append({
            "option": name, "iqm_passes": iqm, "decided": decided,
            "worse_failures": worse, "passes": iqm and not worse,
        })  # fmt: skip
    return found


def markdown(folders: list[Path], tables: dict | None = None) -> str:
    """The verdicts of every sweep folder as one table; ``tables``: a folder's table
    records where the caller has them (``main``), so they are not built again."""
    lines = [
        f"Failed run: fine-tuned score below {FAILED_SCORE:g}. "
        "`python benchmarks/validation_rule.py` (this file's docstring).",
        "",
        "| sweep | option | decided at k = 1 (IQM Δ) | part 1 (IQM) | more failed runs than "
        "the reference (algorithm, k: option vs reference) | the rule |",
        "|---|---|---|---|---|---|",
    ]
    for folder in folders:
        for v in verdicts(folder, (tables or {}).get(folder)):
            lines.append(
                f"| {folder.name} | {v['option']} | {', '.join(v['decided']) or '—'} | "
                f"{'passes' if v['iqm_passes'] else 'kept'} | "
                f"{'; '.join(v['worse_failures']) or '—'} | "
                f"{'**passes**' if v['passes'] else 'kept'} |"
            )
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="point_mass")
    p.add_argument("--preset", default="quick")
    p.add_argument("--experts", required=True, help="a run folder with trained experts")
    p.add_argument("--out", required=True)
    p.add_argument("--options", nargs="*", default=list(OPTIONS), choices=list(OPTIONS))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--val-tasks", type=int, default=3)
    p.add_argument("--set", action="append", default=[], help="applied to every option")
    p.add_argument("--table-only", action="store_true", help="rebuild the table from OUT")
    p.add_argument(
        "--from-preset",
        action="store_true",
        help="every option starts from the preset itself, not from SWEEP_BASE (the quick "
        "preset's own generator f − log π)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="options run side by side as processes (on a card: each allocates what it uses)",
    )
    p.add_argument(
        "--card-share",
        type=float,
        help="each process's share of the card's memory with --jobs above 1, over "
        "XLA_PYTHON_CLIENT_MEM_FRACTION (default: that variable, else 0.9 / --jobs; lower it "
        "where another sweep shares the card)",
    )
    p.add_argument(
        "--algos",
        type=lambda s: tuple(s.split(",")),
        default=(),
        help="run only these of each option's algorithms (comma-separated)",
    )
    p.add_argument(
        "--keep-state",
        action="store_true",
        help="keep the checkpoints, experts and demos (removed after a finished sweep)",
    )
    return p


def parse_args(argv=None) -> argparse.Namespace:
    """The sweep's arguments, checked: a bad one is one line and exit status 2."""
    p = build_parser()
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs must be at least 1, not {args.jobs}")
    if args.card_share is not None and not 0 < args.card_share <= 1:
        p.error(f"--card-share must be in (0, 1], not {args.card_share}")
    known = {a for n in args.options for a in OPTIONS[n][1]}
    if set(args.algos) - known:
        p.error(f"--algos {','.join(sorted(set(args.algos) - known))}: in none of the options")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in args.options if _algos(args, n)]
    if any(OPTIONS[n][3] for n in names) and "base" not in names:
        names.insert(0, "base")  # test-time options adapt from its meta-training
    failed = []
    if not args.table_only:
        failed = _run_all(args, names, out)
    header = (
        f"Validation tasks ({args.val_tasks}), {args.env}, {args.preset} preset, {args.seeds} "
        f"seeds; experts of {args.experts}. `python benchmarks/validate.py` (this file's "
        "docstring)."
    )
    recs = table(out, names)
    print(write_table(out, recs, header))

    print(markdown([out], {out: recs}))
    if not args.keep_state and not failed:
        _slim(out, names)
    return 1 if failed else 0


def _slim(out: Path, names) -> None:
    """What a commit of the sweep keeps: reports, results and configs, not the checkpoints,
    experts and demos (``--experts`` regenerates those)."""
    import shutil

    for name in names:
        for part in ("checkpoints", "experts", "demos*.npz", "curves.csv"):
            for path in (out / name).glob(part):
                if path.is_dir():
                    shutil.rmtree(path)
                else:
                    path.unlink()


if __name__ == "__main__":
    raise SystemExit(main())

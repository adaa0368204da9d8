"""Single-task AIRL with imitation's ``AIRL`` + ``BasicShapedRewardNet`` and SB3 ``PPO``.

Hyperparameters are matched to ours (``benchmarks/compare.py`` builds both sides from one
``MatchedConfig``): 2×32 tanh policy and value nets with log-std init −0.5, PPO clip 0.1,
entropy 0.01, γ 0.99, λ 0.95, 4 epochs, the batch split into the same number of minibatches,
Adam at the same learning rates, ``disc_updates`` discriminator steps of ``disc_batch`` expert
+ ``disc_batch`` generator transitions per round, reward g and potential h 2×32 with running
input normalisation. The generator's observations are not normalised (a VecNormalize would
hand the discriminator normalised generator states beside raw expert states).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from imitation.algorithms.adversarial.airl import AIRL
from imitation.rewards.reward_nets import BasicShapedRewardNet
from imitation.util.logger import configure
from imitation.util.networks import RunningNorm
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from benchmarks.torch_reference.envs import HalfCheetahVelGym, PointMassGym


def env_factory(env_name: str, goal_velocity, friction: float = 1.0):
    """A picklable-by-closure constructor of the gymnasium twin of one of our tasks."""
    if env_name in ("point_mass", "point_mass_friction"):
        return lambda: PointMassGym(goal_velocity, friction)
    if env_name == "half_cheetah_vel":
        return lambda: HalfCheetahVelGym(float(np.asarray(goal_velocity).reshape(-1)[0]))
    raise ValueError(f"no torch reference env for {env_name!r}")


def evaluate(policy, make_env, episodes: int, seed: int) -> float:
    """Mean loss (minus return) of the deterministic policy over ``episodes`` episodes."""
    env = make_env()
    losses = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        total, done = 0.0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += r
            done = term or trunc
        losses.append(-total)
    return float(np.mean(losses))


def run_airl(cfg, make_env, trajectories, seed: int, vec: str = "dummy") -> dict:
    """Trains one AIRL run for ``cfg.timesteps`` env steps; returns timings and final loss.

    ``make_env``: the gymnasium env's constructor (``env_factory``).

    ``vec``: ``dummy`` steps the envs in this process (SB3's default, fastest for cheap envs);
    ``subproc`` one process per env (what users do on a many-core machine)."""
    torch.manual_seed(seed)
    vec_cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}[vec]
    venv = vec_cls([make_env] * cfg.torch_envs)
    venv.seed(seed)
    n_steps = cfg.batch // cfg.torch_envs
    learner = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=cfg.batch // cfg.minibatches,
        n_epochs=cfg.epochs,
        learning_rate=cfg.lr,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip,
        ent_coef=cfg.ent_coef,
        vf_coef=0.5,
        max_grad_norm=0.5,
        policy_kwargs=dict(
            net_arch=dict(pi=[32, 32], vf=[32, 32]),
            activation_fn=torch.nn.Tanh,
            log_std_init=cfg.init_log_std,
        ),
        seed=seed,
        device="cpu",
        verbose=0,
    )
    reward_net = BasicShapedRewardNet(
        venv.observation_space,
        venv.action_space,
        reward_hid_sizes=(32, 32),
        potential_hid_sizes=(32, 32),
        normalize_input_layer=RunningNorm,
        discount_factor=cfg.gamma,
    )
    trainer = AIRL(
        demonstrations=trajectories,
        demo_batch_size=cfg.disc_batch,
        venv=venv,
        gen_algo=learner,
        reward_net=reward_net,
        n_disc_updates_per_round=cfg.disc_updates,
        disc_opt_kwargs={"lr": cfg.disc_lr},
        allow_variable_horizon=False,
        log_dir="/tmp/metairl-torch-reference",
        custom_logger=configure("/tmp/metairl-torch-reference", format_strs=[]),
    )
    t0 = time.perf_counter()
    trainer.train(cfg.timesteps)
    wall = time.perf_counter() - t0
    rounds = cfg.timesteps // cfg.batch
    venv.close()
    return {
        "seed": seed,
        "vec": vec,
        "wall_s": wall,
        "steps_s": cfg.timesteps / wall,
        "s_per_iteration": wall / rounds,
        "final_loss": evaluate(learner, make_env, cfg.eval_episodes, 10_000 + seed),
    }

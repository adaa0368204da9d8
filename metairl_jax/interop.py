"""Demonstrations to and from the formats other IRL tools read: episode dicts (the common
ground), imitation's ``Trajectory`` / ``TrajectoryWithRew`` and Minari datasets.

    episodes = mj.demos_to_episodes(demos)            # list of dicts, numpy
    trajs = mj.to_imitation(demos)                     # needs the `imitation` extra
    demos = mj.from_imitation(trajs, env.episode_length)
    mj.to_minari(demos, "metairl/point_mass-expert-v0", env)   # needs the `minari` extra
    demos = mj.from_minari("metairl/point_mass-expert-v0", env.episode_length)

An episode dict holds ``observations [L+1, obs]`` (the last one the final next-observation),
``actions [L, act]``, ``rewards [L]``, ``terminations [L]`` and ``truncations [L]`` (Minari's
names). A demo row of T steps is one episode, or several where an episode terminated early
and the env reset inside the row; the part after the last such end is an episode whose data
ran out (truncated at its last step). Going back, ``Demos`` need episodes of exactly
``episode_length`` steps (the learners' fixed-shape batches): other lengths are refused.
"""

from __future__ import annotations

import numpy as np

from metairl_jax.checks import optional_module
from metairl_jax.demos import derived_truncation
from metairl_jax.types import Demos


def _one_task(demos: Demos, task_index: int | None) -> dict[str, np.ndarray]:
    arrays = {
        "obs": np.asarray(demos.obs),
        "action": np.asarray(demos.action),
        "next_obs": np.asarray(demos.next_obs),
        "terminated": np.asarray(demos.terminated, bool),
        "reward": None if demos.reward is None else np.asarray(demos.reward, np.float32),
        "truncated": None if demos.truncated is None else np.asarray(demos.truncated, bool),
    }
    if task_index is not None:
        arrays = {k: None if v is None else v[task_index] for k, v in arrays.items()}
    if arrays["obs"].ndim != 3:
        raise ValueError(
            f"expected the demos of one task [K, T, obs] (or pass task_index), got obs of shape "
            f"{arrays['obs'].shape}"
        )
    if arrays["reward"] is None:
        arrays["reward"] = np.full(arrays["terminated"].shape, np.nan, np.float32)
    if arrays["truncated"] is None:
        arrays["truncated"] = derived_truncation(arrays["terminated"])
    return arrays


def demos_to_episodes(demos: Demos, task_index: int | None = None) -> list[dict]:
    """The episodes of one task's demos (``[K, T, ...]``, or ``[n, K, T, ...]`` with
    ``task_index``), in row order, each a dict of numpy arrays (see the module doc)."""
    a = _one_task(demos, task_index)
    episodes = []
    for i in range(a["obs"].shape[0]):
        ends = np.flatnonzero(a["terminated"][i] | a["truncated"][i])
        last = a["obs"].shape[1] - 1
        bounds = [*ends[ends < last].tolist(), last]
        start = 0
        for end in bounds:
            sl = slice(start, end + 1)
            term = a["terminated"][i, sl].copy()
            trunc = a["truncated"][i, sl].copy()
            if not (term[-1] or trunc[-1]):
                trunc[-1] = True  # the row ended inside an episode: its data ran out
            episodes.append(
                {
                    "observations": np.concatenate(
                        [a["obs"][i, sl], a["next_obs"][i, end : end + 1]]
                    ).astype(np.float32),
                    "actions": a["action"][i, sl].astype(np.float32),
                    "rewards": a["reward"][i, sl],
                    "terminations": term,
                    "truncations": trunc,
                }
            )
            start = end + 1
    return episodes


def episodes_to_demos(episodes: list[dict], episode_length: int) -> Demos:
    """``Demos [K, T, ...]`` from K episode dicts of exactly ``episode_length`` steps each
    (``rewards``, ``terminations``, ``truncations`` optional: NaN, the last step, derived)."""
    if not episodes:
        raise ValueError("no episodes to convert")
    rows = []
    for n, ep in enumerate(episodes):
        obs = np.asarray(ep["observations"], np.float32)
        act = np.asarray(ep["actions"], np.float32)
        if act.shape[0] != episode_length or obs.shape[0] != episode_length + 1:
            raise ValueError(
                f"episode {n} has {act.shape[0]} steps ({obs.shape[0]} observations); Demos "
                f"need {episode_length} steps and {episode_length + 1} observations each"
            )
        term = np.zeros(episode_length, bool)
        if ep.get("terminations") is not None:
            term = np.asarray(ep["terminations"], bool).reshape(episode_length)
        elif ep.get("terminal"):  # imitation's one flag for the whole trajectory
            term[-1] = True
        rew = ep.get("rewards")
        rew = np.full(episode_length, np.nan, np.float32) if rew is None else np.asarray(rew)
        trunc = ep.get("truncations")
        trunc = derived_truncation(term) if trunc is None else np.asarray(trunc, bool)
        rows.append((obs[:-1], act, obs[1:], term, rew.astype(np.float32), trunc))
    return Demos(*(np.stack(x) for x in zip(*rows, strict=True)))


# ----------------------------------------------------------------------------- imitation


def _need(module: str, extra: str):
    return optional_module(module, f"metairl_jax.interop ({extra})", f"'metairl-jax[{extra}]'")


def to_imitation(demos: Demos, task_index: int | None = None, with_rewards: bool = True):
    """imitation ``TrajectoryWithRew`` objects (``Trajectory`` when ``with_rewards`` is off or
    the demos have no rewards), one per episode of :func:`demos_to_episodes`."""
    types = _need("imitation.data.types", "imitation")
    out = []
    for ep in demos_to_episodes(demos, task_index):
        common = dict(
            obs=ep["observations"], acts=ep["actions"], infos=None,
            terminal=bool(ep["terminations"][-1]),
        )  # fmt: skip
        if with_rewards and np.all(np.isfinite(ep["rewards"])):
            out.append(types.TrajectoryWithRew(**common, rews=ep["rewards"]))
        else:
            out.append(types.Trajectory(**common))
    return out


def from_imitation(trajectories, episode_length: int) -> Demos:
    """``Demos [K, T, ...]`` from imitation trajectories of ``episode_length`` steps each."""
    episodes = [
        {
            "observations": t.obs,
            "actions": t.acts,
            "rewards": getattr(t, "rews", None),
            "terminal": bool(t.terminal),
        }
        for t in trajectories
    ]
    return episodes_to_demos(episodes, episode_length)


# ----------------------------------------------------------------------------- Minari


def _spaces(obs_size: int, act_size: int):
    spaces = _need("gymnasium.spaces", "minari")
    box = lambda n: spaces.Box(-np.inf, np.inf, (n,), np.float32)  # noqa: E731
    return box(obs_size), box(act_size)


def to_minari(
    demos: Demos,
    dataset_id: str,
    env=None,
    task_index: int | None = None,
    algorithm_name: str = "metairl-jax expert",
    **kwargs,
):
    """Writes one task's demos as the local Minari dataset ``dataset_id`` (under
    ``MINARI_DATASETS_PATH``) and returns it. ``env`` (ours) only names the spaces' sizes;
    ``kwargs`` go to ``minari.create_dataset_from_buffers`` (author, description, …)."""
    minari = _need("minari", "minari")
    from minari.data_collector import EpisodeBuffer  # the optional extra, checked by _need

    episodes = demos_to_episodes(demos, task_index)
    obs_size, act_size = episodes[0]["observations"].shape[-1], episodes[0]["actions"].shape[-1]
    if env is not None and (env.observation_size, env.action_size) != (obs_size, act_size):
        raise ValueError(f"demos of sizes {(obs_size, act_size)} are not of env {env.name!r}")
    obs_space, act_space = _spaces(obs_size, act_size)
    buffers = [
        EpisodeBuffer(
            id=i,
            observations=ep["observations"],
            actions=ep["actions"],
            rewards=np.nan_to_num(ep["rewards"]).tolist(),  # Minari sums them: no NaN
            terminations=ep["terminations"].tolist(),
            truncations=ep["truncations"].tolist(),
        )
        for i, ep in enumerate(episodes)
    ]
    return minari.create_dataset_from_buffers(
        dataset_id,
        buffers,
        algorithm_name=algorithm_name,
        observation_space=obs_space,
        action_space=act_space,
        **kwargs,
    )


def from_minari(dataset, episode_length: int) -> Demos:
    """``Demos [K, T, ...]`` from a Minari dataset (an id or a loaded ``MinariDataset``) whose
    episodes have ``episode_length`` steps each."""
    minari = _need("minari", "minari")
    if isinstance(dataset, str):
        dataset = minari.load_dataset(dataset)
    episodes = [
        {
            "observations": ep.observations,
            "actions": ep.actions,
            "rewards": ep.rewards,
            "terminations": ep.terminations,
            "truncations": ep.truncations,
        }
        for ep in dataset.iterate_episodes()
    ]
    return episodes_to_demos(episodes, episode_length)

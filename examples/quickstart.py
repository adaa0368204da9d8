"""Meta-train PolicyMetaAIRL on four PointMass tasks, adapt to a held-out task from one demo,
and compare with single-task AIRL on the same demo: the final losses and a plot of the
adaptation curves against the task's analytic optimum and the zero action.

    python examples/quickstart.py [--out quickstart.png]

The first block is the README's Python quickstart, verbatim (tests/test_docs.py checks it and
runs this file). A short budget: about 40 s on a 2-core CPU; drop the
``dataclasses.replace`` for the quick preset's budget.
"""

import argparse

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--out", default="quickstart.png", help="where the plot goes (PNG or PDF)")
args = parser.parse_args()

# --- the README's Python quickstart -------------------------------------------------------
import dataclasses

import jax

import metairl_jax as mj

env = mj.make_env("point_mass")
meta = dataclasses.replace(
    mj.preset("quick", "point_mass").meta, meta_iterations=3, adapt_timesteps=40_000
)  # drop the replace for the preset's budget
tasks = env.sample_tasks(jax.random.PRNGKey(0), 5)  # 4 training tasks, 1 test task
demos = jax.vmap(lambda t, k: mj.optimal_demos(env, t, k, 4))(
    tasks, jax.random.split(jax.random.PRNGKey(1), 5)
)
train_tasks, train_demos = (jax.tree.map(lambda a: a[:4], x) for x in (tasks, demos))
test_task, test_demos = (jax.tree.map(lambda a: a[4], x) for x in (tasks, demos))

spec = mj.get_algorithm("policy_meta_airl")
meta_state, _ = mj.meta_train(spec, meta, env, train_tasks, train_demos, jax.random.PRNGKey(2))
adapt = jax.jit(mj.make_adapt(spec, meta, env))
_, res = adapt(meta_state, test_task, test_demos, 1, jax.random.PRNGKey(3))  # k = 1 demo
zero, best = env.zero_action_loss(test_task), env.optimal_loss(test_task)
score = mj.normalized_score(res["loss"], zero, best)
print(f"1-shot loss {float(res['loss']):.2f}, normalised score {float(score):.3f}")
# --- end of the README's block ------------------------------------------------------------

# Single-task AIRL from scratch on the same demo and budget: nothing transfers.
airl = mj.get_algorithm("airl")
airl_state, _ = mj.meta_train(airl, meta, env, train_tasks, train_demos, jax.random.PRNGKey(2))
_, res_airl = jax.jit(mj.make_adapt(airl, meta, env))(
    airl_state, test_task, test_demos, 1, jax.random.PRNGKey(3)
)
score_airl = mj.normalized_score(res_airl["loss"], zero, best)
print(f"AIRL from scratch: loss {float(res_airl['loss']):.2f}, score {float(score_airl):.3f}")

import matplotlib  # noqa: E402

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(5, 3.5))
for name, r in (("PolicyMetaAIRL", res), ("AIRL (no transfer)", res_airl)):
    ax.plot(r["curve_steps"], r["curve"], marker="o", label=name)
ax.axhline(float(best), color="k", ls="--", label="analytic optimum")
ax.axhline(float(zero), color="grey", ls=":", label="zero action")
ax.set(xlabel="test-task env steps", ylabel="ground-truth loss", title="PointMass, k = 1 demo")
ax.legend()
fig.tight_layout()
fig.savefig(args.out)
print(f"plot: {args.out}")

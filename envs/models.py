"""The MuJoCo envs' named models: the lineage's, and the variants measured against it.

A model is a set of ``envs.mjx_vel.MJXVelEnv`` options. Kept apart from mjx_vel (no MuJoCo
import) so that a config can be checked before anything heavy loads. ``DEFAULT_MODEL`` is the
one kept; docs/reports/fidelity.md ("The MuJoCo models") gives each model's cost per step on
the card and its check against native MuJoCo.
"""

from __future__ import annotations

# Each env's models, the lineage's first. ``xml``: a file of envs/assets (else the env's own);
# options left out take MJXVelEnv's defaults.
MODELS: dict[str, dict[str, dict]] = {
    "half_cheetah_vel": {
        # gym's and rllab's half_cheetah.xml: default geom contype 1, so every geom meets the floor
        "gym": dict(all_geoms_collide=True),
        # brax's half_cheetah.xml as shipped: default contype 0, the torso and shins pass through
        "brax": dict(all_geoms_collide=False),
    },
    "ant_vel": {
        # inverse_rl/envs/ant_env.py's CustomAnt (assets/inverse_rl_ant.xml): RK4 (line 10),
        # every geom against the floor (line 21), its eye capsules, −1 while qpos[2] < 0.2
        # (lines 220–221), the control cost on the raw action (line 216)
        "inverse_rl": dict(
            xml="inverse_rl_ant.xml", integrator="rk4", flip_cost=1.0, raw_action_cost=True
        ),
        # the same with MuJoCo's Euler integrator
        "inverse_rl_euler": dict(xml="inverse_rl_ant.xml", flip_cost=1.0, raw_action_cost=True),
        # assets/custom_ant.xml: four zero-mass foot spheres alone touch the floor, two light
        # eyes, Euler, no flip penalty, the clipped action's cost: the earlier stored experts'
        # model (docs/reports/fidelity.md, "The MuJoCo models")
        "feet": dict(),
    },
}
# The lineage's model where it costs at most 2x a step on the card; inverse_rl's RK4 costs more,
# so AntVel keeps its contacts and eyes with Euler (docs/reports/fidelity.md, "The MuJoCo models")
DEFAULT_MODEL = {"half_cheetah_vel": "gym", "ant_vel": "inverse_rl_euler"}


def options(env: str, model: str | None) -> tuple[str, dict]:
    """``(model name, its options)``; ``None`` is the env's default. Raises ``ValueError``
    naming the valid models."""
    model = DEFAULT_MODEL[env] if model is None else model
    if model not in MODELS.get(env, {}):
        valid = ", ".join(MODELS[env]) if env in MODELS else f"none ({env} has no named models)"
        raise ValueError(f"{env}: unknown model {model!r}; valid: {valid}")
    return model, dict(MODELS[env][model])


def check_model(env: str, model: str) -> None:
    """``options``' check for a config's ``env_model`` (before anything heavy loads)."""
    try:
        options(env, model)
    except ValueError as e:
        raise ValueError(f"env_model: {e}") from None

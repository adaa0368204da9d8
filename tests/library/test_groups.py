"""Adaptation runs vmapped in groups (``parallel.map_runs``) give one vmap's results, and
``parallel.run_group`` picks a group that fits the memory it is given."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from metairl_jax import parallel
from metairl_jax.parallel import make_mesh, map_runs, run_group


def _f(x, w, scale):
    return {"y": jnp.tanh(x @ w) * scale, "n": jnp.sum(x**2)}


@pytest.mark.parametrize("group", [1, 3, 7, 10])
def test_groups_equal_one_vmap(group):
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    x = jax.random.normal(k1, (7, 3, 4))
    w = jax.random.normal(k2, (7, 4, 2))
    full = jax.jit(map_runs(_f, 2))(x, w, 2.0)
    grouped = jax.jit(map_runs(_f, 2, group))(x, w, 2.0)
    for a, b in zip(jax.tree.leaves(full), jax.tree.leaves(grouped), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6)
    one = _f(x[4], w[4], 2.0)  # and each run is the unbatched function of its own inputs
    np.testing.assert_allclose(np.asarray(grouped["y"][4]), np.asarray(one["y"]), rtol=1e-5)


def _sort_outer(x):  # temporaries of n² floats: sort cannot fuse away its input
    return jnp.sort((x[:, None] * x[None]).ravel())[:5]


def test_run_group_fits_the_memory_it_is_given(monkeypatch):
    mesh = make_mesh(1)
    one = [jnp.ones(500)]
    _, per_run = run_group(_sort_outer, one, 1, mesh)
    assert per_run >= 500 * 500 * 4  # the n² temporaries are counted
    monkeypatch.setattr(parallel, "device_memory", lambda m: 10**12)
    assert run_group(_sort_outer, one, 100, mesh)[0] is None  # all fit at once
    monkeypatch.setattr(parallel, "device_memory", lambda m: int(25.5 * per_run))
    group, _ = run_group(_sort_outer, one, 100, mesh, fraction=0.4)
    assert group == 10  # 40 % of 25.5 runs' memory
    assert run_group(_sort_outer, one, 10, mesh, fraction=0.4)[0] is None  # 10 fit
    monkeypatch.setattr(parallel, "device_memory", lambda m: 1)
    assert run_group(_sort_outer, one, 100, mesh)[0] == 1  # never fewer than one run
    monkeypatch.setattr(parallel, "device_memory", lambda m: None)
    assert run_group(_sort_outer, one, 100, mesh)[0] is None  # no estimate: all at once


def test_device_memory_is_known_here():
    assert parallel.device_memory(make_mesh(1)) > 2**28


def test_a_group_that_runs_out_of_memory_is_halved_and_repeated():
    """An adaptation group that does not fit the device after all (other processes on the
    card) is halved and the call repeated with the same arguments, giving one vmap's results;
    other errors, and a group of one that does not fit, still raise."""
    x = jax.random.normal(jax.random.PRNGKey(1), (10, 3, 4))
    w = jax.random.normal(jax.random.PRNGKey(2), (10, 4, 2))
    built, logged = [], []

    def build(group, fits=3):
        built.append(group)

        def fn(x, w):
            if group is None or group > fits:  # as XLA reports a device out of memory
                raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory (fake)")
            return jax.jit(map_runs(_f, 2, group))(x, w, 2.0)

        return (fn,)

    call = parallel.halving_on_oom(build, None, 10, logged.append)
    out = call(0, x, w)
    assert built == [None, 5, 2] and len(logged) == 2, (built, logged)
    assert "10 runs at a time" in logged[0] and "groups of 2" in logged[1]
    full = jax.jit(map_runs(_f, 2))(x, w, 2.0)
    np.testing.assert_allclose(np.asarray(out["y"]), np.asarray(full["y"]), rtol=1e-6)
    call(0, x, w)  # the halved group is kept: no more rebuilds
    assert built == [None, 5, 2]
    with pytest.raises(jax.errors.JaxRuntimeError, match="RESOURCE_EXHAUSTED"):
        parallel.halving_on_oom(lambda g: build(g, fits=0), 4, 10)(0, x, w)

    class Pending:  # a result whose error surfaces only when it is waited for
        def block_until_ready(self):
            raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory (async)")

    def late(group):
        if group is not None and group <= 3:
            return build(group)
        built.append(group)
        return (lambda *a: Pending(),)

    built.clear()
    out = parallel.halving_on_oom(late, None, 10)(0, x, w)
    assert built == [None, 5, 2], built
    np.testing.assert_allclose(np.asarray(out["y"]), np.asarray(full["y"]), rtol=1e-6)

    def broken(group):
        def fn(*a):
            raise jax.errors.JaxRuntimeError("INTERNAL: something else")

        return (fn,)

    with pytest.raises(jax.errors.JaxRuntimeError, match="INTERNAL"):
        parallel.halving_on_oom(broken, None, 10)(0, x, w)

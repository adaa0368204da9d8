"""The one host loop of every long stage: chunks, checkpoints, resume, interrupt."""

import numpy as np
import pytest

from metairl_jax.protocol.stage import Stage, Stop


def _step(carry, start, n):
    """Appends the units start..start+n-1 (a carry whose shape grows, as the curves do)."""
    return {"x": np.concatenate([carry["x"], np.arange(start, start + n, dtype=np.float32)])}, n


def _like(done):
    return {"x": np.zeros(done, np.float32)}


def test_a_stage_cut_and_resumed_ends_as_an_uninterrupted_one(tmp_path):
    whole = Stage("s", units=7, chunk=3).run(_like(0), _step, _like)
    np.testing.assert_array_equal(whole["x"], np.arange(7))
    seen = []

    def stop_after_first(carry, start, n):
        if start >= 3:
            raise KeyboardInterrupt
        return _step(carry, start, n)

    stage = Stage("s", units=7, chunk=3, ckpt_dir=tmp_path / "ck")
    with pytest.raises(KeyboardInterrupt):
        stage.run(_like(0), stop_after_first, _like)
    resumed = Stage("s", units=7, chunk=3, ckpt_dir=tmp_path / "ck")
    out = resumed.run(_like(0), _step, _like, lambda d, i, dt: seen.append((d, dt is None)))
    assert resumed.restored == 3
    assert seen == [(3, True), (6, False), (7, False)]  # restored, then the two chunks left
    np.testing.assert_array_equal(out["x"], whole["x"])


def test_save_every_s_skips_saves_but_always_saves_the_last(tmp_path, monkeypatch):
    from metairl_jax import checkpoint

    saved = []
    real = checkpoint.Checkpointer.save
    monkeypatch.setattr(
        checkpoint.Checkpointer, "save", lambda self, s, t: (saved.append(s), real(self, s, t))
    )
    Stage("s", units=5, chunk=1, ckpt_dir=tmp_path / "a", save_every_s=1e9).run(
        _like(0), _step, _like
    )
    assert saved == [5]
    saved.clear()
    Stage("s", units=3, chunk=1, ckpt_dir=tmp_path / "b").run(_like(0), _step, _like)
    assert saved == [1, 2, 3]


def test_a_recorded_signal_stops_before_the_next_chunk():
    ran = []

    def step(carry, start, n):
        ran.append(start)
        Stop.signum = 15  # as the handler records a SIGTERM whose exception was swallowed
        return carry, None

    try:
        with pytest.raises(KeyboardInterrupt):
            Stage("s", units=4).run({"x": np.zeros(1)}, step)
    finally:
        Stop.signum = None
    assert ran == [0]

"""Checkpoints (metairl_jax/checkpoint.py): round trip, what is kept, and the one-line errors
for a damaged or foreign checkpoint."""

import shutil

import jax.numpy as jnp
import numpy as np
import pytest

from metairl_jax.checkpoint import Checkpointer, CheckpointError


def _tree(x: float):
    return {"params": {"w": jnp.full((3, 2), x), "b": jnp.arange(2.0) + x}, "step": jnp.int32(7)}


def test_round_trip_keeps_values_dtypes_and_the_latest_steps(tmp_path):
    ck = Checkpointer(tmp_path / "ck", max_to_keep=2)
    assert ck.latest_step() is None
    for step in (1, 2, 3):
        ck.save(step, _tree(float(step)))
    assert ck.latest_step() == 3
    assert sorted(p.name for p in (tmp_path / "ck").iterdir() if p.name.isdigit()) == ["2", "3"]
    got = ck.restore(3, _tree(0.0))
    np.testing.assert_array_equal(got["params"]["w"], np.full((3, 2), 3.0))
    assert got["step"].dtype == np.int32 and int(got["step"]) == 7
    assert isinstance(got["params"]["b"], np.ndarray)  # host arrays: any mesh accepts them
    ck.close()
    again = Checkpointer(tmp_path / "ck")  # a new process finds the same latest step
    assert again.latest_step() == 3
    np.testing.assert_array_equal(again.restore(2, _tree(0.0))["params"]["b"], [2.0, 3.0])
    again.close()


def test_a_save_killed_before_its_rename_leaves_the_last_good_step(tmp_path):
    """Orbax writes a step into a temporary folder and renames it when complete: a folder
    left by a killed save is not a step."""
    ck = Checkpointer(tmp_path / "ck")
    ck.save(1, _tree(1.0))
    ck.close()
    shutil.copytree(tmp_path / "ck" / "1", tmp_path / "ck" / "2.orbax-checkpoint-tmp-123")
    again = Checkpointer(tmp_path / "ck")
    assert again.latest_step() == 1
    np.testing.assert_array_equal(again.restore(1, _tree(0.0))["params"]["w"], np.ones((3, 2)))
    again.close()


def test_truncated_or_foreign_checkpoints_give_one_line_errors(tmp_path):
    ck = Checkpointer(tmp_path / "ck")
    ck.save(1, _tree(1.0))
    other = {"params": {"w": jnp.zeros((4, 2)), "b": jnp.zeros(2)}, "step": jnp.int32(0)}
    with pytest.raises(CheckpointError, match="from another config") as e:
        ck.restore(1, other)
    assert "\n" not in str(e.value) and "(4, 2)" in str(e.value)
    for f in (tmp_path / "ck" / "1").rglob("*"):  # truncate every data file
        if f.is_file() and f.stat().st_size > 0 and "METADATA" not in f.name.upper():
            f.write_bytes(f.read_bytes()[: f.stat().st_size // 3])
    with pytest.raises(CheckpointError) as e:
        ck.restore(1, _tree(0.0))
    msg = str(e.value)
    assert "\n" not in msg and "cannot be restored" in msg and "delete that folder" in msg
    ck.close()

"""benchmarks/commit_state.py turns a call's packed grid state into archives to commit: one
per top-level run folder, under the size limit, replacing every older archive of the tag, and
only after the new ones were seen to unpack to the packed state."""

import os
import tarfile

from benchmarks import commit_state, gpu_grid


def _packed(tmp_path, sizes):
    """A call's ``state_t.tgz``: an experts' folder with its log and a cut run folder."""
    runs = tmp_path / "dev" / "runs"
    for name, n in sizes.items():
        (runs / name / "ckpt").mkdir(parents=True)
        (runs / name / "config.json").write_text("{}")
        (runs / name / "ckpt" / "state.bin").write_bytes(os.urandom(n))
    (runs / "mj_exp_x.log").write_text("experts log\n")
    packed = tmp_path / "state_t.tgz"
    with tarfile.open(packed, "w:gz") as t:
        t.add(runs, arcname="runs")
    return runs, packed


def _archive(path, runs, *names):
    with tarfile.open(path, "w:gz") as t:
        for n in names:
            t.add(runs / n, arcname=f"runs/{n}")


def test_the_state_is_repacked_a_folder_an_archive_replacing_the_old(tmp_path, capsys):
    """A packed folder replaces the committed one whole; a committed folder the call did not
    pack (another env's grid) is kept; every old archive of the tag goes, no other tag's."""
    runs, packed = _packed(tmp_path, {"mj_exp_x": 1000, "mj_t_x": 2000})
    old = tmp_path / "old" / "runs"
    for name in ("mj_t_x", "mj_exp_y"):  # an older copy of the run, and another env's experts
        (old / name / "stale").mkdir(parents=True)
        (old / name / "config.json").write_text("{}")
        (old / name / "stale" / "ckpt.bin").write_bytes(os.urandom(500))
    state = tmp_path / "state"
    state.mkdir()
    _archive(state / "state_t.tgz", old, "mj_t_x")
    _archive(state / "state_t_03.tgz", old, "mj_exp_y")
    (state / "state_u_00.tgz").write_bytes(b"another tag")
    assert commit_state.main([str(packed), "--tag", "t", "--state-dir", str(state)]) == 0
    got = sorted(p.name for p in state.iterdir())
    assert got == ["state_t_00.tgz", "state_t_01.tgz", "state_t_02.tgz", "state_u_00.tgz"], got
    names = [set(tarfile.open(state / n).getnames()) for n in got[:3]]
    assert "runs/mj_exp_x.log" in names[0] and not names[0] & names[1] & names[2]
    fresh = tmp_path / "fresh" / "runs"
    fresh.mkdir(parents=True)
    gpu_grid._unpack_state(fresh, "t", state)
    (runs / "mj_exp_y").mkdir()
    (old / "mj_exp_y").rename(runs / "mj_exp_y" / "x")  # what the fresh folder must hold
    want = {k.replace("mj_exp_y/x/", "mj_exp_y/"): v for k, v in commit_state._files(runs).items()}
    assert commit_state._files(fresh) == want  # no stale file of the older mj_t_x
    # the same folder packs to the same bytes: an unchanged experts' archive is no new blob
    again = tmp_path / "again"
    commit_state.repack([state / "state_t_00.tgz", state / "state_t_01.tgz"], "t", again)
    assert (again / "state_t_00.tgz").read_bytes() == (state / "state_t_00.tgz").read_bytes()


def test_the_same_content_written_again_later_packs_to_the_same_bytes(tmp_path):
    """A card rewrites unchanged files (the demos' records) on every resume: their new times
    must not make the experts' archive a new blob."""
    runs, packed = _packed(tmp_path, {"mj_exp_x": 1000})
    first = tmp_path / "first"
    commit_state.repack([packed], "t", first)
    for f in runs.rglob("*"):
        os.utime(f, (1_000_000_000, 1_000_000_000))
    with tarfile.open(packed, "w:gz") as t:
        t.add(runs, arcname="runs")
    second = tmp_path / "second"
    commit_state.repack([packed], "t", second)
    assert (second / "state_t_00.tgz").read_bytes() == (first / "state_t_00.tgz").read_bytes()


def test_a_folder_too_big_or_the_compile_cache_replaces_nothing(tmp_path, capsys):
    _, packed = _packed(tmp_path, {"mj_exp_x": 1000, "mj_t_x": 50_000})
    state = tmp_path / "state"
    state.mkdir()
    _archive(state / "state_t_00.tgz", tmp_path / "dev" / "runs", "mj_exp_x")
    before = (state / "state_t_00.tgz").read_bytes()
    args = ["--tag", "t", "--state-dir", str(state), "--max-bytes", "20000"]
    assert commit_state.main([str(packed), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: mj_t_x/ckpt/state.bin:") and "\n" not in err, err
    assert [p.name for p in state.iterdir()] == ["state_t_00.tgz"]
    cache = tmp_path / "state_t_cache.tgz"
    packed.rename(cache)
    assert commit_state.main([str(cache), *args]) == 2
    assert "compile cache" in capsys.readouterr().err
    assert commit_state.main([str(tmp_path / "nothing.tgz"), *args]) == 2
    assert (state / "state_t_00.tgz").read_bytes() == before


def test_a_run_folder_too_big_for_one_archive_is_split_at_its_subfolders(tmp_path):
    """A cut run's checkpoints can outgrow one archive: it commits in parts, which a fresh
    checkout unpacks whole and a warm machine holding the folder leaves alone."""
    runs, packed = _packed(tmp_path, {"mj_exp_x": 1000, "mj_t_x": 9000})
    for sub in ("a", "b"):  # two more checkpoints of the cut run, each alone under the limit
        (runs / "mj_t_x" / "ckpt" / sub).mkdir()
        (runs / "mj_t_x" / "ckpt" / sub / "state.bin").write_bytes(os.urandom(9000))
    with tarfile.open(packed, "w:gz") as t:
        t.add(runs, arcname="runs")
    state = tmp_path / "state"
    made = commit_state.repack([packed], "t", state, max_bytes=20_000)
    assert len(made) >= 3 and all(p.stat().st_size < 20_000 for p in made), made
    holding = [
        p for p in made if any(n.startswith("runs/mj_t_x") for n in tarfile.open(p).getnames())
    ]
    assert len(holding) >= 2, "the big folder went into one archive"
    fresh = tmp_path / "fresh" / "runs"
    fresh.mkdir(parents=True)
    gpu_grid._unpack_state(fresh, "t", state)
    assert commit_state._files(fresh) == commit_state._files(runs)
    warm = tmp_path / "warm" / "runs"
    (warm / "mj_t_x").mkdir(parents=True)
    (warm / "mj_t_x" / "config.json").write_text("{}")  # a newer copy of the run, on the card
    gpu_grid._unpack_state(warm, "t", state)
    assert sorted(p.name for p in (warm / "mj_t_x").iterdir()) == ["config.json"]
    assert (warm / "mj_exp_x" / "ckpt" / "state.bin").is_file()

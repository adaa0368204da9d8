"""benchmarks/gpu_records.py: a lease's packs become the records folder and the committed
state, each step's archives named by its pack folder, each tag committed once."""

import tarfile

from benchmarks import commit_state, gpu_grid, gpu_records
from benchmarks import lease_queue as lq


def _state(path, runs, folder):
    (runs / folder).mkdir(parents=True, exist_ok=True)
    (runs / folder / "config.json").write_text(f'{{"run": "{folder}"}}')
    with tarfile.open(path, "w:gz") as t:
        t.add(runs / folder, arcname=f"runs/{folder}")


def test_a_lease_of_two_steps_becomes_records_and_state(tmp_path):
    dev = tmp_path / "dev"
    out, lease = dev / "pack", dev / "lease"
    (out / "ant").mkdir(parents=True)
    lease.mkdir()
    (lease / "steps.json").write_text("[]")
    (lease / "00.log").write_text("step log\n")
    for d, card in ((out, "H100 80GB HBM3\ncores 16\n"), (out / "ant", "H100 other\n")):
        (d / "card.txt").write_text(card)
        (d / "mj_paper.tgz").write_bytes(b"results of " + d.name.encode())
        (d / "state_paper_cache.tgz").write_bytes(b"a compile cache")
    _state(out / "state_paper.tgz", dev / "runs", "mj_exp_half_cheetah_vel")
    _state(out / "ant" / "state_paper.tgz", dev / "runs", "mj_exp_ant_vel")
    state = tmp_path / "state"
    state.mkdir()
    _state(state / "state_paper_00.tgz", tmp_path / "old", "mj_paper_point_mass")  # kept
    parts, left = lq.pack([lease, out], tmp_path / "packs")
    assert not left
    records = tmp_path / "records" / "card_a"
    assert gpu_records.main([str(records), *map(str, parts), "--state-dir", str(state)]) == 0
    got = sorted(p.relative_to(records).as_posix() for p in records.rglob("*") if p.is_file())
    assert got == ["ant_mj_paper.tgz", "card.txt", "lease/00.log", "lease/steps.json",
                   "mj_paper.tgz"], got  # fmt: skip
    assert (records / "card.txt").read_text().startswith("H100 80GB HBM3")  # the queue's --out
    assert (records / "ant_mj_paper.tgz").read_bytes() == b"results of ant"
    fresh = tmp_path / "fresh" / "runs"
    fresh.mkdir(parents=True)
    gpu_grid._unpack_state(fresh, "paper", state)
    assert sorted(commit_state._files(fresh)) == [
        "mj_exp_ant_vel/config.json", "mj_exp_half_cheetah_vel/config.json",
        "mj_paper_point_mass/config.json",
    ]  # fmt: skip


def test_packs_without_a_grid_folder_are_one_line_exit_2(tmp_path, capsys):
    lease = tmp_path / "lease"
    lease.mkdir()
    (lease / "steps.json").write_text("[]")
    parts, _ = lq.pack([lease], tmp_path / "packs")
    args = [str(tmp_path / "rec"), *map(str, parts), "--state-dir", str(tmp_path / "s")]
    assert gpu_records.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: no pack holds") and "\n" not in err
    assert gpu_records.main([str(tmp_path / "rec"), str(tmp_path / "none.tgz")]) == 2

"""The lease queue (benchmarks/lease_queue.py): steps run in order by a detached process,
which outlives the call that starts it, and packs bring back only result files."""

from __future__ import annotations

import json
import os
import sys
import tarfile
import time
from pathlib import Path

import pytest

from benchmarks import lease_queue as lq


def _queue(tmp_path, *lines):
    q = tmp_path / "queue.sh"
    q.write_text("\n".join(lines) + "\n")
    return q


def test_steps_run_in_order_detached_from_the_caller_after_start_returns(tmp_path):
    mark = tmp_path / "mark"
    q = _queue(
        tmp_path,
        "# a comment is no step",
        f"sleep 1; echo one >> {mark}",
        "",
        "exit 3",
        f"echo two >> {mark}",
    )
    folder = tmp_path / "lease"
    t0 = time.monotonic()
    proc = lq.start(q, folder)
    assert time.monotonic() - t0 < 0.9 and not (folder / "DONE").exists()  # it did not wait
    assert os.getsid(proc.pid) != os.getsid(0)  # a call's end kills its own group, not this
    assert [s["state"] for s in lq.status(folder)][1:] == ["queued", "queued"]
    assert lq.wait(folder, 30)
    proc.wait()
    assert mark.read_text() == "one\ntwo\n"  # a failed step does not stop the ones after it
    assert [s["state"] for s in lq.status(folder)] == ["exit 0", "exit 3", "exit 0"]


def test_a_folder_that_holds_a_queue_is_not_reused_and_an_empty_queue_is_refused(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)  # a folder named relative to another directory than the root's
    folder = tmp_path / "lease"
    lq.start(_queue(tmp_path, "true"), Path("lease")).wait()
    assert lq.status(folder) == [{"step": 0, "command": "true", "state": "exit 0"}]
    with pytest.raises(SystemExit, match="already holds a queue"):
        lq.start(_queue(tmp_path, "true"), folder)
    with pytest.raises(SystemExit, match="has no step"):
        lq.start(_queue(tmp_path, "# only a comment", ""), tmp_path / "other")


def test_pack_keeps_results_not_checkpoints_and_splits_into_parts(tmp_path, monkeypatch):
    monkeypatch.setattr(lq, "ROOT", tmp_path)
    run = tmp_path / "runs" / "val" / "opt"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "meta.json").write_text("{}")
    (run / "demos.npz").write_bytes(b"x" * 10)
    for name in ("results.json", "run.log", "table.md"):
        (run / name).write_text("y" * 60)
    (run / "curves.csv").write_text("z" * 500)  # over the part size: named, not packed
    (run / "state_x.tgz").write_bytes(b"t" * 20)  # a launcher's archive: packed
    named = tmp_path / "extra.bin"  # named itself: packed whatever its suffix
    named.write_bytes(b"s" * 10)
    parts, left_out = lq.pack([tmp_path / "runs" / "val", named], tmp_path / "out", part_bytes=100)
    names = [sorted(tarfile.open(p).getnames()) for p in parts]
    opt = "runs/val/opt/"
    assert names == [[opt + "results.json"], [opt + "run.log", opt + "state_x.tgz"],
                     ["extra.bin", opt + "table.md"]]  # fmt: skip
    assert len(left_out) == 1 and "curves.csv" in left_out[0]


def test_pack_waits_at_most_its_wait_and_says_what_is_still_running(tmp_path, capsys):
    folder = tmp_path / "lease"
    proc = lq.start(_queue(tmp_path, "sleep 30"), folder)
    try:
        t0 = time.monotonic()
        assert (
            lq.main(["pack", "--dir", str(folder), "--wait", "0.5", "--out", str(tmp_path / "o")])
            == 0
        )
        assert time.monotonic() - t0 < 10
        text = capsys.readouterr().out
        assert "queue still running" in text and "[00] running: sleep 30" in text
        state = json.loads((tmp_path / "o" / "status.json").read_text())
        assert state["done"] is False and state["steps"][0]["state"] == "running"
    finally:
        os.killpg(proc.pid, 9)
        proc.wait()


def test_bad_input_is_one_clear_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        lq.main(["pack", "--dir", str(tmp_path / "none"), "--out", str(tmp_path / "o")])
    assert e.value.code == 2 and "holds no queue" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        lq.main(["start", str(tmp_path / "missing.sh"), "--dir", str(tmp_path / "l")])
    assert e.value.code == 2 and "does not exist" in capsys.readouterr().err


def test_pack_stops_at_what_one_call_can_bring_back_and_names_the_rest(tmp_path, monkeypatch):
    monkeypatch.setattr(lq, "ROOT", tmp_path)
    monkeypatch.setattr(lq, "MAX_PARTS", 2)
    for i in range(4):
        (tmp_path / f"r{i}.json").write_text("x" * 80)
    parts, left_out = lq.pack([tmp_path], tmp_path / "out", part_bytes=100)
    assert len(parts) == 2 and [x.split(" ")[0] for x in left_out] == [
        str(tmp_path / "r2.json"), str(tmp_path / "r3.json"),
    ]  # fmt: skip
    assert all("no part left" in x for x in left_out)


def test_with_a_lease_every_step_sees_its_end(tmp_path, monkeypatch):
    """``--lease S``: ``$LEASE_END`` (epoch seconds) in each step, which gpu_grid.py's
    deadline never passes; without it the steps see none."""
    monkeypatch.delenv("LEASE_END", raising=False)
    mark = tmp_path / "mark"
    q = _queue(tmp_path, f'echo "${{LEASE_END:-none}}" >> {mark}', f'echo "$LEASE_END" >> {mark}')
    t0 = time.time()
    lq.start(q, tmp_path / "lease", lease=600).wait()
    ends = [float(x) for x in mark.read_text().split()]
    assert len(ends) == 2 and ends[0] == ends[1] and abs(ends[0] - (t0 + 600)) < 5, ends
    mark.unlink()
    lq.start(_queue(tmp_path, f'echo "${{LEASE_END:-none}}" > {mark}'), tmp_path / "l2").wait()
    assert mark.read_text().strip() == "none"
    with pytest.raises(SystemExit):
        lq.main(["start", str(q), "--dir", str(tmp_path / "l3"), "--lease", "0"])


def test_a_compile_cache_is_packed_after_every_state(tmp_path):
    out = tmp_path / "pack"
    (out / "ant").mkdir(parents=True)
    for f in ("ant/state_paper.tgz", "ant/state_paper_cache.tgz", "state_paper.tgz"):
        (out / f).write_bytes(b"x")
    (out / "state_beyond_cache.tgz").write_bytes(b"x")
    got = [f.relative_to(out).as_posix() for f in lq.result_files([out])]
    assert got == ["ant/state_paper.tgz", "state_paper.tgz", "ant/state_paper_cache.tgz",
                   "state_beyond_cache.tgz"], got  # fmt: skip


def test_a_cut_lease_stops_the_running_step_and_the_later_ones_see_it(tmp_path, monkeypatch):
    """``cut --in S``: a later call that finds less device time left moves the lease's end
    earlier; the running step's wait (gpu_grid.py's, ``_gpu.wait_all``) SIGINTs its child by
    then, and the next step's deadline is the cut one, not the lease it was started with."""
    monkeypatch.delenv("LEASE_END", raising=False)
    monkeypatch.delenv("LEASE_FILE", raising=False)
    py = f"{sys.executable} -c"
    q = _queue(
        tmp_path,
        f'{py} "import subprocess; from benchmarks._gpu import Deadline, wait_all; '
        f"d = Deadline(600); p = subprocess.Popen(['sleep', '600']); wait_all([p], d, 2); "
        f"print('stopped', p.returncode)\"",
        f"{py} \"from benchmarks._gpu import Deadline; print('left', Deadline(600).left())\"",
    )
    folder = tmp_path / "lease"
    proc = lq.start(q, folder, lease=600)
    time.sleep(1.0)
    assert not lq.wait(folder, 0)  # the first step waits on its 600 s child
    t0 = time.monotonic()
    assert lq.main(["cut", "--dir", str(folder), "--in", "4"]) == 0
    assert lq.wait(folder, 30), (folder / "00.log").read_text()
    proc.wait()
    assert time.monotonic() - t0 < 120  # not the 600 s it was started with (a loaded CI: 24 s)
    assert "stopped" in (folder / "00.log").read_text()
    left = float((folder / "01.log").read_text().split()[-1])
    assert left < 4, left  # the cut end, though $LEASE_END still says 600 s
    end = float((folder / "lease_end").read_text())
    assert lq.cut(folder, 1000) == end  # never later than it was
    with pytest.raises(SystemExit):
        lq.main(["cut", "--dir", str(folder), "--in", "-1"])

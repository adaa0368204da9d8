"""benchmarks/python_quickstart.py times the README's own Python block, with the compilation
cache off, and reports the median (the run itself is the README test's, tests/test_docs.py)."""

import subprocess

import pytest

from benchmarks import python_quickstart as pq
from benchmarks.python_quickstart import readme_python_block


def test_it_runs_the_readme_block_uncached_and_prints_the_median(monkeypatch, capsys):
    calls = []

    def fake_run(cmd, cwd, env, check):
        calls.append((cmd[-1], env["METAIRL_COMPILE_CACHE"]))

    times = iter([0.0, 5.0, 10.0, 12.0, 20.0, 21.0])  # three runs: 5, 2, 1 s
    monkeypatch.setattr(subprocess, "run", fake_run)
    monkeypatch.setattr(pq.time, "perf_counter", lambda: next(times))
    assert pq.main(["--runs", "3"]) == 0
    assert calls == [(readme_python_block(), "0")] * 3
    assert "median over 3 runs: 2.0 s" in capsys.readouterr().out


def test_no_runs_is_one_clear_error(capsys):
    with pytest.raises(SystemExit) as e:
        pq.main(["--runs", "0"])
    assert e.value.code == 2
    assert "--runs=0 must be at least 1" in capsys.readouterr().err

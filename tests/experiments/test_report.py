"""Tables and figures from results.json (experiments/report.py)."""

import json

import numpy as np


def test_report_curve_table_reads_the_curves():
    """The report's adaptation-speed table: the curves' values at 0, ~10 %, ~30 % and 100 % of
    the budget, for the smallest and largest k."""
    from experiments.report import curve_table

    steps = [0, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
    res = {
        "config": {"shots": [1, 4, 16]},
        "algos": ["airl", "meta_rnn"],
        "curves": {
            a: {
                "steps": steps,
                "loss": {str(k): [k + o + i for i in range(11)] for k in (1, 4, 16)},
            }
            for a, o in (("airl", 0.0), ("meta_rnn", 0.5))
        },
    }
    text = curve_table(res)
    assert "| algorithm | 0 | 100 | 300 | 1,000 |" in text
    assert "| AIRL (single task) | 1.00 | 2.00 | 4.00 | 11.00 |" in text
    assert "| Meta-RNN | 16.50 | 17.50 | 19.50 | 26.50 |" in text  # k = 16 block
    assert "k = 4" not in text
    # a trial-based algorithm's evaluation points fall elsewhere (quick preset: 32,000 vs
    # 20,000 steps a block): its nearest point per column, never an index past its curve
    res["curves"]["meta_rnn"] = {
        "steps": [0, 160, 320, 480, 640, 800, 960],
        "loss": {str(k): [k + 0.5 + i for i in range(7)] for k in (1, 4, 16)},
    }
    text = curve_table(res)
    assert "| Meta-RNN | 1.50 | 2.50 | 3.50 | 7.50 |" in text  # at 0, 160, 320, 960
    assert "— :" not in text
    # a curve that starts late (its single-task AIRL for r̂ ran first) has no value before
    res["curves"]["meta_rnn"]["steps"] = [250, 400, 550, 700, 850, 1000, 1150]
    text = curve_table(res)
    assert "| Meta-RNN | — | — | 2.50 | 7.50 |" in text  # 300 → 400; 1,150 is the budget
    assert "| algorithm | 0 | 115 | 345 | 1,150 |" in text
    assert "— : before the algorithm's first evaluation" in text
    # the header names that algorithm's whole test-task interaction; the others start at 0
    from experiments.report import _late_start_lines

    (line, _) = _late_start_lines(res)
    assert "Meta-RNN 1,150 in all, of them 250 on a separate single-task AIRL" in line
    assert "AIRL (single task)" not in line
    res["curves"]["meta_rnn"]["steps"][0] = 0
    assert _late_start_lines(res) == []


def test_expert_only_report_tables_and_plots_the_experts(tmp_path):
    """An expert-only run folder's report: per task sorted by the one scalar task parameter,
    the seed-mean expert loss against the zero action, test tasks starred; the figure is a
    PNG and no meta-IRL figure is attempted. A non-scalar task falls back to the task index."""
    from experiments import report

    rows = [
        {
            "task": i,
            "goal_velocity": v,
            "expert_loss": e,
            "zero_action_loss": z,
            "optimal_loss": 0.0,
            "normalized_score": [1.0] * len(e),
        }
        for i, (v, e, z) in enumerate(
            ((1.0, [1.0, 3.0], 10.0), (0.5, [1.0, 1.0], 5.0), (2.0, [8.0, 8.0], 16.0))
        )
    ]
    res = {
        "env": "ant_vel",
        "algos": ["expert"],
        "config": {"n_train_tasks": 2},
        "experts": rows,
        "loss_curve": [5.0, 4.0, 3.0],
    }
    text = report.experts_table(res)
    lines = [ln for ln in text.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert lines == [
        "| 0.50 | 1.0 | 5.0 | 0.200 |",
        "| 1.00 | 2.0 | 10.0 | 0.200 |",
        "| 2.00* | 8.0 | 16.0 | 0.500 |",
    ], text
    assert "median 0.200, max 0.500" in text
    (tmp_path / "results.json").write_text(json.dumps(res))
    report.build(tmp_path)
    assert (tmp_path / "experts.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "figure3.png").exists()
    for r in rows:
        r["goal"] = [r.pop("goal_velocity"), 0.0]
    assert report.experts_table(res).splitlines()[0].startswith("| task |")


def test_table1_without_reoptimisation_says_so():
    """A run without reoptimisation (the gpu preset's) gets a sentence, not an empty table."""
    from experiments.report import table1

    res = {"config": {"reoptimize": False, "reoptimize_shots": [1]}, "env": "point_mass"}
    assert table1(res).startswith("No reoptimisation in this run") and "|" not in table1(res)


def test_curves_csv_is_tidy_and_agrees_with_the_rows(tiny_pma_run):
    """curves.csv: one line per (algorithm, seed, task, k, evaluation point); each run's
    first point is its zero-shot loss, its last its final loss, the score the row's formula."""
    import csv

    res = json.loads((tiny_pma_run / "results.json").read_text())
    with open(tiny_pma_run / "curves.csv") as f:
        lines = list(csv.DictReader(f))
    steps = res["curves"]["policy_meta_airl"]["steps"]
    assert len(lines) == len(res["rows"]) * len(steps)
    for row in res["rows"]:
        run = [
            x
            for x in lines
            if (int(x["seed"]), int(x["test_task"]), int(x["k"]))
            == (row["seed"], row["test_task"], row["k"])
        ]
        assert [int(x["test_env_steps"]) for x in run] == steps
        assert float(run[0]["loss"]) == row["zero_shot_loss"]
        assert float(run[-1]["loss"]) == row["loss"]
        assert float(run[-1]["score"]) == row["score"]  # the row's float32 formula
    # the mean of the runs' curves is the results' mean curve
    k = str(res["config"]["shots"][0])
    mean = np.mean([r["curve"] for r in res["rows"] if str(r["k"]) == k], axis=0)
    np.testing.assert_allclose(mean, res["curves"]["policy_meta_airl"]["loss"][k], rtol=1e-5)


def test_report_gives_the_iqm_with_its_interval(tiny_pma_run):
    res = json.loads((tiny_pma_run / "results.json").read_text())
    entry = res["summary"]["policy_meta_airl"][str(res["config"]["shots"][0])]
    iqm = entry["score_iqm"]
    assert iqm["low"] <= iqm["iqm"] <= iqm["high"]
    assert iqm["runs"] == res["config"]["seeds"] * res["config"]["n_test_tasks"]
    from experiments.report import report_md

    text = report_md(res, json.loads((tiny_pma_run / "timing.json").read_text()))
    assert "Interquartile mean over all seed × task runs" in text
    assert f"{iqm['iqm']:.3f} [{iqm['low']:.3f}, {iqm['high']:.3f}]" in text


def test_runs_record_epic_and_the_report_tables_it(tiny_pma_run):
    """Every PointMass row has an EPIC distance in [0, 1], the summary aggregates them over
    seeds like the losses, and the report shows them per k with the rank correlations."""
    res = json.loads((tiny_pma_run / "results.json").read_text())
    eps = [r["epic"] for r in res["rows"]]
    assert all(0.0 <= e <= 1.0 for e in eps), eps
    assert len(set(eps)) > 1  # one per run, not one constant
    k = str(res["config"]["shots"][0])
    per_seed = [
        np.mean([r["epic"] for r in res["rows"] if str(r["k"]) == k and r["seed"] == s])
        for s in sorted({r["seed"] for r in res["rows"]})
    ]
    entry = res["summary"]["policy_meta_airl"][k]["epic"]
    np.testing.assert_allclose(entry["mean"], np.mean(per_seed), rtol=1e-6)
    assert entry["best"] == min(per_seed)
    from experiments.report import epic_correlations, report_md

    text = report_md(res, None)
    assert "## EPIC: learned vs true reward" in text
    c = epic_correlations(res["rows"])
    n_reopt = sum(r["reopt_score"] is not None for r in res["rows"])
    assert c["reopt_score"]["runs"] == n_reopt and c["score"]["runs"] == len(eps)
    assert f"{c['reopt_score']['rho']:+.2f} ({n_reopt} runs)" in text


def test_spearman_matches_a_hand_ranking():
    from experiments.report import _spearman

    assert _spearman([1, 2, 3, 4], [10, 20, 30, 40]) == 1.0
    np.testing.assert_allclose(_spearman([1, 2, 3, 4], [40, 30, 20, 10]), -1.0)
    # ranks (1, 2, 3, 4) vs (2, 1, 4, 3): 1 − 6·4 / (4·15) = 0.6
    np.testing.assert_allclose(_spearman([1, 2, 3, 4], [2, 1, 4, 3]), 0.6)
    assert np.isnan(_spearman([1, 1, 1], [1, 2, 3]))


def test_an_algorithm_that_infers_the_task_gets_its_theta_fixed_row(tiny_pma_run):
    """PEMIRL's rows as the report reads them (the tiny run's rows under PEMIRL's name: the
    same fields, zero_shot_loss among them): a θ-fixed row beside the fine-tuned one, and the
    sentence saying what θ fixed means for it. The slow CLI test of tests/algorithms/
    test_pemirl.py makes a real PEMIRL run's folder."""
    from experiments.report import report_md

    text = (tiny_pma_run / "results.json").read_text().replace('"policy_meta_airl"', '"pemirl"')
    res = json.loads(text)
    assert res["algos"] == ["pemirl"] and all("zero_shot_loss" in r for r in res["rows"])
    report = report_md(res, None)
    assert "| PEMIRL, θ fixed |" in report and "| PEMIRL |" in report
    assert "PEMIRL too: the task inferred from the k demos" in report
    plain = report_md(json.loads((tiny_pma_run / "results.json").read_text()), None)
    assert "θ fixed |" not in plain  # PolicyMetaAIRL fine-tunes only


def test_a_merged_algorithm_from_another_machine_is_named_beside_the_timings():
    from experiments.report import machine_lines

    h200 = {"platform": "linux", "cpu_count": 16, "jax": "0.1", "backend": "gpu"}
    h100 = {**h200, "device_kind": "NVIDIA H100"}
    h200["device_kind"] = "NVIDIA H200"
    assert machine_lines({"machine": h200}) == [
        "Machine: linux, 16 CPUs, jax 0.1 on gpu (NVIDIA H200).",
        "",
    ]
    lines = machine_lines({"machine": h200, "machines": {"airl": h200, "meta_attention": h100}})
    assert (
        lines[1]
        == "Meta-Attention ran on another machine: linux, 16 CPUs, jax 0.1 on gpu (NVIDIA H100)."
    )
    assert len(lines) == 3


def test_failed_runs_are_counted_per_algorithm_with_their_theta_fixed_reading():
    """Runs below −1 (worse than the zero action by more than its gap to the reference) are
    listed per algorithm, with the θ-fixed score of those runs for a contextual policy; an
    algorithm with none gets no row, and a report without any gets no table."""
    from experiments.report import _failed_lines, failed_runs

    def row(algo, seed, task, score, zero_shot_loss=None):
        return {
            **{"algo": algo, "seed": seed, "test_task": task, "k": 1, "score": score},
            **{"zero_action_loss": 10.0, "reference_loss": 0.0, "zero_shot_loss": zero_shot_loss},
        }

    rows = [
        row("airl", 0, 0, 0.98), row("airl", 1, 0, 0.97),
        row("meta_attention", 0, 0, 0.9, 2.0), row("meta_attention", 1, 0, -27.0, 2.0),
        row("meta_attention", 1, 1, -1.5, 4.0), row("meta_attention", 2, 0, -1.0, 2.0),
    ]  # fmt: skip
    got = failed_runs(rows)
    assert set(got) == {"meta_attention"}  # -1.0 itself is not below -1
    f = got["meta_attention"]
    assert (f["n"], f["of"], f["seeds"], f["worst"]) == (2, 4, [1], -27.0)
    assert abs(f["theta_fixed"] - 0.7) < 1e-6  # θ fixed 0.8 and 0.6: fine-tuning broke them
    lines = _failed_lines({"rows": rows})
    assert "| Meta-Attention | 2 of 4 | 1 | -27.00 | 0.700 |" in lines
    assert failed_runs(rows[:3]) == {} and _failed_lines({"rows": rows[:3]}) == []
    assert failed_runs([row("meta_airl", 0, 0, -3.0)])["meta_airl"]["theta_fixed"] is None


def test_a_resumed_folder_keeps_the_machine_its_finished_algorithm_ran_on(tmp_path):
    """A run resumed on another card keeps each finished algorithm's machine in timing.json, and
    the report names it; a machine that differs only in its git revision is not "another"."""
    from experiments.experiment import _finished_so_far
    from experiments.report import machine_lines
    from experiments.results import timing_record

    h100 = {"platform": "linux", "cpu_count": 16, "jax": "0.1", "backend": "gpu"}
    h100 |= {"device_kind": "NVIDIA H100", "git": "a"}
    h200 = {**h100, "device_kind": "NVIDIA H200", "git": "b"}
    results = {"algos": ["meta_rnn_reward"], "rows": [{"algo": "meta_rnn_reward"}]}
    (tmp_path / "results.json").write_text(
        json.dumps({**results, "curves": {"meta_rnn_reward": [1]}})
    )
    (tmp_path / "timing.json").write_text(
        json.dumps({"machine": h100, "algos": {"meta_rnn_reward": {"wall_s": 5.0}}})
    )
    rows, extras = _finished_so_far(tmp_path, resume=True)
    assert rows == results["rows"] and extras["meta_rnn_reward"]["machine"] == h100
    extras["meta_attention"] = {"curves": [2], "timing": {"wall_s": 3.0}}
    rec = timing_record(extras, h200, {"data_s": 1.0})
    assert rec["machine"] == h200 and rec["data_s"] == 1.0
    assert rec["machines"] == {"meta_rnn_reward": h100, "meta_attention": h200}
    assert rec["algos"] == {"meta_rnn_reward": {"wall_s": 5.0}, "meta_attention": {"wall_s": 3.0}}
    assert machine_lines(rec)[1].startswith("Meta-RNN-reward ran on another machine:")
    assert "machines" not in timing_record({"airl": {"timing": {}}}, h200)  # nothing resumed
    same_card = {"meta_rnn_reward": {"timing": {}, "machine": {**h200, "git": "c"}}}
    assert len(machine_lines(timing_record(same_card, h200))) == 2  # one machine line only
    # a second resume keeps the per-algorithm machines, not the last run's
    (tmp_path / "timing.json").write_text(json.dumps(rec))
    (tmp_path / "results.json").write_text(
        json.dumps({"algos": list(extras), "rows": [], "curves": {a: [] for a in extras}})
    )
    assert {a: e["machine"] for a, e in _finished_so_far(tmp_path, True)[1].items()} == {
        "meta_rnn_reward": h100,
        "meta_attention": h200,
    }


def test_table1_ratios_are_over_the_ground_truth_beside_the_papers_on_ant():
    """Table 1 as ratios: each mean reoptimised loss over the ground-truth row's, and on AntVel
    the paper's 100-shot ratios beside them (AIRL 952.40 / 326.87 = 2.91×, the others 1.88×);
    none without a ground-truth row."""
    from experiments.report import table1_ratios

    def res(env, gt):
        summary = {
            a: {"1": {"reopt_loss": {"mean": m}}, "100": {"reopt_loss": {"mean": 2 * m}}}
            for a, m in (("airl", 60.0), ("meta_rnn", 30.0))
        }
        return {
            "env": env,
            "algos": ["airl", "meta_rnn"],
            "config": {"reoptimize": True, "reoptimize_shots": [1, 100]},
            "summary": summary,
            "reopt_ground_truth": gt,
        }

    text = table1_ratios(res("ant_vel", {"mean": 20.0}))
    assert "| AIRL (single task) | 3.00× | 6.00× | 2.91× |" in text, text
    assert "| Meta-RNN | 1.50× | 3.00× | — |" in text and "the paper (100-shot)" in text
    other = table1_ratios(res("half_cheetah_vel", {"mean": 20.0}))
    assert "| AIRL (single task) | 3.00× | 6.00× |" in other and "paper" not in other
    assert table1_ratios(res("ant_vel", None)) == ""

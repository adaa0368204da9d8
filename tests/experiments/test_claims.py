"""The paper's claims decided from rows (experiments/claims.py): synthetic rows whose verdict
is known by construction."""

import numpy as np

from experiments.claims import CLAIMS as ALL
from experiments.claims import claims_table, decide, evaluate


def _rows(scores: dict, k=1, zero_shot: dict | None = None):
    """Rows of ``{algo: [seeds, tasks] scores}`` with zero action loss 10, reference 0."""
    rows = []
    for algo, m in scores.items():
        for s, row in enumerate(np.asarray(m)):
            for p, v in enumerate(row):
                zs = None if zero_shot is None or algo not in zero_shot else zero_shot[algo][s][p]
                rows.append(
                    {
                        "algo": algo,
                        "k": k,
                        "seed": s,
                        "test_task": p,
                        "score": float(v),
                        "loss": 10 * (1 - v),
                        "zero_action_loss": 10.0,
                        "reference_loss": 0.0,
                        "zero_shot_loss": 10 * (1 - (v if zs is None else zs)),
                    }
                )
    return rows


def _claim(text):
    return next(c for c in ALL if c.text.startswith(text))


def test_a_consistent_gap_is_reproduced_noise_is_undecided_a_reversal_refuted():
    rng = np.random.default_rng(0)
    base = rng.normal(0.8, 0.1, size=(20, 5))
    degrade = _claim("Meta-AIRL's fine-tuning")
    worse = _rows({"meta_airl": base - 0.3, "airl": base, "policy_meta_airl": base + 0.01})
    assert decide(degrade, worse, 1)["verdict"] == "reproduced"
    tied = _rows(
        {
            "meta_airl": rng.normal(0.8, 0.3, size=(20, 5)),
            "airl": rng.normal(0.8, 0.3, size=(20, 5)),
            "policy_meta_airl": base + 1.0,
        }
    )
    assert decide(degrade, tied, 1)["verdict"] == "undecided"  # below one, level with the other
    better = _rows({"meta_airl": base + 0.1, "airl": base, "policy_meta_airl": base})
    assert decide(degrade, better, 1)["verdict"] == "refuted"
    assert decide(degrade, _rows({"meta_airl": base}), 1) is None  # AIRL missing: no verdict


def test_near_optimal_against_the_tolerance():
    rng = np.random.default_rng(1)
    near = _claim("PolicyMetaAIRL ≈ optimal")
    assert (
        decide(near, _rows({"policy_meta_airl": rng.normal(0.99, 0.005, (10, 3))}), 1)["verdict"]
        == "reproduced"
    )
    assert (
        decide(near, _rows({"policy_meta_airl": rng.normal(0.7, 0.05, (10, 3))}), 1)["verdict"]
        == "refuted"
    )
    assert (
        decide(near, _rows({"policy_meta_airl": rng.normal(0.95, 0.3, (10, 3))}), 1)["verdict"]
        == "undecided"
    )


def test_meta_rnn_is_decided_under_both_readings():
    """Fine-tuned Meta-RNN as good as the rest, θ fixed far below: 'worst' is undecided or
    refuted under one reading and reproduced under the other; rows without a stored
    zero_shot_score get it from their zero_shot_loss."""
    rng = np.random.default_rng(2)
    base = rng.normal(0.8, 0.05, size=(20, 5))
    scores = {
        a: base + rng.normal(0, 0.01, base.shape)
        for a in ("meta_rnn", "airl", "meta_airl", "policy_meta_airl")
    }
    rows = _rows(scores, zero_shot={"meta_rnn": base - 0.5})
    found = evaluate(rows, "point_mass_friction", (1,))
    worst = {d["reading"]: d["verdict"] for d in found if d["claim"].startswith("Meta-RNN")}
    assert worst["θ fixed"] == "reproduced" and worst["fine-tuned"] != "reproduced"
    assert "Meta-RNN" not in claims_table(rows, "point_mass", (1,))  # a Friction claim
    table = claims_table(rows, "point_mass_friction", (1,))
    assert table.count("| Meta-RNN worst on PointMassFriction | 1 |") == 2


def test_the_claims_command_marks_each_k_and_refuses_a_missing_run(tmp_path, capsys):
    import json

    from experiments.claims import main

    rng = np.random.default_rng(5)
    base = rng.normal(0.8, 0.05, size=(6, 3))
    rows = _rows({"meta_airl": base - 0.4, "airl": base, "policy_meta_airl": base})
    rows += _rows({"meta_airl": base - 0.4, "airl": base, "policy_meta_airl": base}, k=2)
    res = {"env": "point_mass", "rows": rows, "config": {"shots": [1, 2]}}
    (tmp_path / "results.json").write_text(json.dumps(res))
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| Meta-AIRL's fine-tuning degrades on the test task | fine-tuned | 1 ✓ · 2 ✓ |" in out
    assert main([str(tmp_path / "none")]) == 2
    assert "not found" in capsys.readouterr().out

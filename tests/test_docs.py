"""The docs' results tables are the stored runs' own numbers: each algorithm row of a
"Results (..., one H200)" section of docs/reports/results-mujoco.md equals the row of the
report.md that `experiments.hosts` wrote from that run's results.json, and that report agrees
with the results.json it came from; docs/reports/fidelity.md's grids and the README's headline
table are the stored reports' rows; every relative link of the README and docs/ resolves."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
NAMES = {
    "airl": "AIRL (single task)",
    "meta_airl": "Meta-AIRL",
    "policy_meta_airl": "PolicyMetaAIRL",
    "meta_rnn": "Meta-RNN",
}
ALL = tuple(NAMES)
# (docs/reports/results-mujoco.md heading, results folder, the algorithms its tables hold)
RUNS = [
    (
        "## Results (HalfCheetahVel, gpu preset cut short, one H200)",
        "h200_run9_half_cheetah_vel_algos",
        ALL,
    ),
    ("## Results (AntVel, gpu preset cut short, one H200)", "h200_run12_ant_vel_algos", ALL),
    (
        "### AntVel: PolicyMetaAIRL at the preset's 512,000 test-task steps (run13)",
        "h200_run13_ant_vel_policy_meta_airl_512k",
        ("policy_meta_airl",),
    ),
    (
        "## Results (HalfCheetahVel, paper preset, one card)",
        "h100_run51/half_cheetah_vel_three",
        ("airl", "meta_airl", "policy_meta_airl"),
    ),
]
NUM = re.compile(r"[−-]?\d+\.\d+")


def _numbers(cell_row: str) -> list[float]:
    return [float(x.replace("−", "-")) for x in NUM.findall(cell_row)]


def _rows(text: str, heading: str) -> dict[str, list[list[float]]]:
    """Algorithm rows of the tables after ``heading`` up to the next '## ' or '### ' heading:
    for each name, the numbers of each table in order (loss table first, then the score)."""
    body = text[text.index(heading) :]
    ends = [e for e in (body.find("\n## ", 1), body.find("\n### ", 1)) if e > 0]
    body = body[: min(ends)] if ends else body
    rows: dict[str, list[list[float]]] = {n: [] for n in NAMES.values()}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = cells[0].replace("*", "").strip()
        if line.startswith("|") and name in rows and len(cells) == 4:
            rows[name].append(_numbers(line[line.index("|", 1) :]))
    return rows


@pytest.mark.parametrize(("heading", "run", "algos"), RUNS, ids=[r[1] for r in RUNS])
def test_mujoco_gpu_tables_are_the_stored_results(heading, run, algos):
    folder = ROOT / "docs" / "reports" / "data" / "gpu" / run
    ours = _rows((ROOT / "docs" / "reports" / "results-mujoco.md").read_text(), heading)
    report = (folder / "report.md").read_text()
    loss, score = _rows(report, "## Loss"), _rows(report, "## Normalised")
    res = json.loads((folder / "results.json").read_text())
    assert sorted(res["algos"]) == sorted(algos)
    for name in NAMES.values():
        if name not in (NAMES[a] for a in algos):
            assert ours[name] == loss[name] == [], name
            continue
        assert len(ours[name]) == 2 and len(ours[name][0]) == 9, (run, name, ours[name])
        # newer reports follow the score table with its IQM table in the same section
        assert ours[name] == loss[name] + score[name][:1], (run, name)
    # the report's loss means are those of results.json's rows
    for algo in algos:
        for j, k in enumerate((1, 10, 100)):
            losses = [r["loss"] for r in res["rows"] if r["algo"] == algo and r["k"] == k]
            assert len(losses) == res["config"]["seeds"] * res["config"]["n_test_tasks"]
            assert abs(np.mean(losses) - ours[NAMES[algo]][0][3 * j]) < 0.006, (run, algo, k)


def test_mujoco_paper_preset_iqm_and_table1_rows_are_the_report_lines():
    """The IQM and Table 1 rows under the paper-preset heading are lines of the stored report,
    cell for cell (the loss and score tables are checked against results.json above)."""
    heading = "### HalfCheetahVel at the paper preset: IQM, the claims and Table 1"
    paper = "## Results (HalfCheetahVel, paper preset"
    run, algos = next((r, a) for h, r, a in RUNS if h.startswith(paper))
    report = (ROOT / "docs" / "reports" / "data" / "gpu" / run / "report.md").read_text()
    body = (ROOT / "docs" / "reports" / "results-mujoco.md").read_text()
    body = body[body.index(heading) :]
    body = body[: body.find("\n## ", 1)]
    labels = (*NAMES.values(), "ground truth")
    rows = [line for line in body.splitlines() if line.startswith("| ") and "---" not in line]
    rows = [r for r in rows if r[2:].startswith(labels)]
    assert len(rows) >= 2 * len(algos) + 1, rows  # each algorithm's IQM and Table 1 rows
    lines = set(report.splitlines())
    assert [r for r in rows if r not in lines] == []


def _score_row(report: str, name: str) -> str:
    """The cells after the name of ``name``'s row in the report's normalised-score table."""
    body = report[report.index("## Normalised score") :]
    for line in body.splitlines():
        if line.startswith(f"| {name} |"):
            return line[len(f"| {name} |") :].strip()
    raise AssertionError(f"no {name} row in the report")


# docs/reports/fidelity.md's post-fix grid rows: (env heading, row label, results folder,
# report name)
_PM, _FR = "Normalised score, PointMass:", "Normalised score, PointMassFriction:"
_PM1, _FR1 = (
    "Normalised score, PointMass, first grid:",
    "Normalised score, PointMassFriction, first grid:",
)
FIDELITY_ROWS = [
    *[(_PM, n, "h200_six_point_mass", n) for n in NAMES.values()],
    *[(_FR, n, "h200_six_point_mass_friction", n) for n in NAMES.values()],
    *[(_PM1, n, "h100_paper_trpo_point_mass", n) for n in list(NAMES.values())[:3]],
    (_PM1, "Meta-RNN", "h100_h200_paper_trpo_meta_rnn_point_mass", "Meta-RNN"),
    (_FR1, "AIRL (single task)", "h100_paper_trpo_point_mass_friction", "AIRL (single task)"),
    (_FR1, "Meta-AIRL, step 0.1", "h100_paper_trpo_point_mass_friction", "Meta-AIRL"),
    (
        _FR1,
        "Meta-AIRL, step 0.5 (its validation choice)",
        "h200_paper_trpo_step05_meta_airl_point_mass_friction",
        "Meta-AIRL",
    ),
    (_FR1, "PolicyMetaAIRL", "h100_paper_trpo_point_mass_friction", "PolicyMetaAIRL"),
    (_FR1, "Meta-RNN", "h100_h200_paper_trpo_meta_rnn_point_mass_friction", "Meta-RNN"),
]
# the two algorithms beyond the paper, beside the four in the same grid
BEYOND = ("Meta-RNN-reward", "Meta-Attention")
SIX = {"point_mass": "h200_six_point_mass", "point_mass_friction": "h200_six_point_mass_friction"}


def _fidelity_row(table: str, label: str) -> str:
    doc = (ROOT / "docs" / "reports" / "fidelity.md").read_text()
    body = doc[doc.index(table) :]
    body = body[: body.index("\n\n", body.index("|---"))]
    ours = [ln for ln in body.splitlines() if ln.startswith(f"| {label} |")]
    assert len(ours) == 1, (label, ours)
    return ours[0][len(f"| {label} |") :].strip()


@pytest.mark.parametrize(("table", "label", "run", "name"), FIDELITY_ROWS)
def test_fidelity_grid_rows_are_the_stored_reports(table, label, run, name):
    report = (ROOT / "docs" / "reports" / "data" / "gpu" / run / "report.md").read_text()
    assert _fidelity_row(table, label) == _score_row(report, name)


def test_fidelity_validation_table_is_the_stored_validation_runs():
    doc = (ROOT / "docs" / "reports" / "fidelity.md").read_text()
    envs = {"PointMass": "point_mass", "PointMassFriction": "point_mass_friction"}
    seen = 0
    for line in doc[doc.index("## The Reptile step chosen on validation tasks") :].splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) != 5 or cells[0] not in envs:
            continue
        env, name, *steps, chosen = cells
        got = []
        for tag in ("01", "05"):
            report = ROOT / f"docs/reports/data/gpu/h200_val_step{tag}_{envs[env]}/report.md"
            text = report.read_text()
            assert "validation tasks" in text
            k1 = _score_row(text, name).split("|")[0].strip()
            got.append(k1.replace("best ", ""))
        assert steps == got, (env, name)
        means = [float(g.split(" ± ")[0]) for g in got]
        assert chosen == ("0.1" if means[0] >= means[1] else "0.5")
        seen += 1
    assert seen == 4


# the README's headline, per env: the 20-seed reports it reads, the newest first (a row comes
# from the first that has it; docs/reports/fidelity.md, "20 seeds" and "run34")
S20 = {
    "point_mass": ("h100_s20d/point_mass",),
    "point_mass_friction": ("h100_run45/point_mass_friction",),
}


def _s20_rows(marker: str) -> list[dict]:
    gpu = ROOT / "docs" / "reports" / "data" / "gpu"
    out = []
    for runs in S20.values():
        rows = {}
        for run in runs:
            for r in _table_after((gpu / run / "report.md").read_text(), marker):
                rows.setdefault(r[0], r[1])
        out.append(rows)
    return out


# fidelity.md's 20-seed tables: (stored report, the section they follow, the env's name)
RUN33 = "### The PointMass paper grids with 20 seeds"
RUN35 = "### All seven at 20 seeds on one set of experts"
RUN36 = "### Friction at its presets: Meta-RNN at 0.1 and Meta-RNN-reward"
RUN37 = "### Meta-RNN's reward step on the card's validation tasks"
RUN45 = "### Meta-RNN-reward on Friction at its own step, 20 seeds"
S20_TABLES = (
    ("h200_s20/point_mass", RUN33, "PointMass"),
    ("h200_s20/point_mass_friction", RUN33, "PointMassFriction"),
    ("h200_s20b/point_mass_friction", "### PointMassFriction on new experts", "PointMassFriction"),
    ("h200_s20b/point_mass_pemirl", "PEMIRL on PointMass at a bonus of 0", "PointMass"),
    ("h100_s20d/point_mass", RUN35, "PointMass"),
    ("h100_s20d/point_mass_friction", RUN35, "PointMassFriction"),
    ("h100_run36/point_mass_friction", RUN36, "PointMassFriction"),
    ("h100_run37/point_mass_friction", RUN37, "PointMassFriction"),
    ("h100_run45/point_mass_friction", RUN45, "PointMassFriction"),
)


def test_the_20_seed_tables_are_the_stored_reports():
    fidelity = (ROOT / "docs" / "reports" / "fidelity.md").read_text()
    for run, section, name in S20_TABLES:
        report = (ROOT / "docs" / "reports" / "data" / "gpu" / run / "report.md").read_text()
        doc = fidelity[fidelity.index(section) :]
        mine = doc[doc.index(f"Normalised score, {name} (mean") :]
        for ours, theirs in (
            ("Normalised score", "## Normalised score"),
            ("IQM over seed", "Interquartile mean"),
            ("Table 1, ", "## Table 1"),
        ):
            assert _table_after(mine, ours) == _table_after(report, theirs), (run, theirs)


def test_readme_headline_is_the_k1_column_of_the_20_seed_grids():
    readme = (ROOT / "README.md").read_text()
    scores, iqms = _s20_rows("## Normalised score"), _s20_rows("Interquartile mean")
    per_env = list(zip(scores, iqms, strict=True))
    seen = 0
    for name, *cells in _table_after(readme, "## Headline result"):
        want = []
        for score, iqm in per_env:
            want += [score[name], iqm[name]] if name in score else ["not yet ‡", ""]
        got = [c.replace(" †", "").replace("−", "-") for c in cells]
        assert got == want, name
        seen += 1
    assert seen == 7


def _anchors(md: str) -> set[str]:
    out = set()
    for line in md.splitlines():
        m = re.match(r"^#{1,6} (.*)", line)
        if m:
            a = re.sub(r"[^\w\- ]", "", m.group(1).lower()).replace(" ", "-")
            out.add(a)
    return out


@pytest.mark.parametrize(
    "page",
    [
        "README.md",
        "benchmarks/README.md",
        "docs/reports/data/gpu/README.md",
        *sorted(
            p.relative_to(ROOT).as_posix()
            for p in (ROOT / "docs").rglob("*.md")
            if "data" not in p.relative_to(ROOT / "docs").parts  # run records, as written
        ),
    ],
)
def test_relative_links_resolve(page):
    path = ROOT / page
    text = path.read_text()
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://", "mailto:")):
            continue
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        assert dest.exists(), (page, target)
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest.read_text()), (page, target)


def _registered():
    from metairl_jax import algorithms

    return list(algorithms.names())


@pytest.mark.parametrize("name", _registered())
def test_each_algorithm_page_holds_its_files_pseudo_code(name):
    """docs/algorithms/NAME.md's text block is the pseudo-code its file opens with, and the
    docs index links the page."""
    import importlib
    import textwrap

    doc = importlib.import_module(f"metairl_jax.algorithms.{name}").__doc__
    code = re.search(r"\n\n((?:    .*\n|[ ]*\n)+)", doc)
    assert code, f"metairl_jax/algorithms/{name}.py opens with no indented pseudo-code"
    page = (ROOT / "docs" / "algorithms" / f"{name}.md").read_text()
    block = re.search(r"```text\n(.*?)\n```", page, re.S).group(1)
    assert block == textwrap.dedent(code.group(1)).strip("\n")
    assert f"algorithms/{name}.md" in (ROOT / "docs" / "index.md").read_text()


def test_readme_python_quickstart_is_the_example():
    """The README's Python block is examples/quickstart.py's first part, verbatim."""
    from benchmarks.python_quickstart import readme_python_block

    code = readme_python_block()
    example = ROOT / "examples" / "quickstart.py"
    assert code.strip() in example.read_text(), "README block differs from examples/quickstart.py"


@pytest.mark.slow  # ~2.5 min: docs/testing.md
def test_the_python_quickstart_runs(tmp_path, capsys, monkeypatch):
    """The example runs: the README block, then single-task AIRL on the same demo, the plot."""
    import runpy

    example = ROOT / "examples" / "quickstart.py"
    plot = tmp_path / "q.png"
    monkeypatch.setattr("sys.argv", [str(example), "--out", str(plot)])
    runpy.run_path(str(example), run_name="__main__")
    lines = capsys.readouterr().out.strip().splitlines()
    first = next(x for x in lines if x.startswith("1-shot loss"))
    loss, score = (float(x) for x in re.findall(r"[-\d.]+(?=,|$)", first))
    assert np.isfinite(loss) and score > 0.3, first  # 3 meta-iterations: better than nothing
    airl = next(x for x in lines if x.startswith("AIRL from scratch"))
    assert np.isfinite(float(re.findall(r"loss ([-\d.]+)", airl)[0]))
    assert plot.is_file() and plot.stat().st_size > 10_000


def test_fidelity_value_clip_table_is_the_stored_runs():
    doc = (ROOT / "docs" / "reports" / "fidelity.md").read_text()
    body = doc[doc.index("## Value clipping of the quick preset's PPO generator") :]
    envs = {"PointMass": "point_mass", "PointMassFriction": "point_mass_friction"}
    seen = 0
    for line in body[: body.index("\n## ")].splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) != 4 or cells[0] not in envs:
            continue
        for clip, cell in zip(("true", "false"), cells[2:], strict=True):
            run = ROOT / f"docs/reports/data/value-clip/{envs[cells[0]]}_clip_{clip}"
            k1 = _score_row((run / "report.md").read_text(), cells[1]).split("|")[0].strip()
            assert cell == k1.replace("best ", ""), (cells, clip)
        seen += 1
    assert seen == 4


def test_the_readme_test_command_is_what_ci_runs_and_constraints_cover_it():
    """The README's test command is `.ci/run`'s install and pytest lines; constraints.txt
    names every package the test extra needs, directly or not (`python .ci/freeze.py`)."""
    import importlib.util

    readme = (ROOT / "README.md").read_text()
    body = readme[readme.index("Install and run the tests") :]
    cmd = body[body.index("```bash\n") + 8 : body.index("\n```", body.index("```bash"))]
    install, test = (c.strip() for c in cmd.split("&&"))
    ci = (ROOT / ".ci" / "run").read_text()
    assert f"python -m {install} " in ci.replace("-q ", "")
    assert test in ci
    spec = importlib.util.spec_from_file_location("freeze", ROOT / ".ci" / "freeze.py")
    freeze = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(freeze)
    pinned = {
        line.split("==")[0]
        for line in (ROOT / "constraints.txt").read_text().splitlines()
        if "==" in line
    }
    needed = set(freeze.closure("metairl-jax", {"test"})) - {"metairl-jax"}
    assert needed <= pinned, f"not in constraints.txt (run python .ci/freeze.py): {needed - pinned}"


def test_beyond_the_paper_tables_are_the_stored_reports():
    """docs/reports/beyond-the-paper.md's score and EPIC tables are the stored quick runs'
    report rows (k = 1 and k = 8 columns of each env)."""
    doc = (ROOT / "docs" / "reports" / "beyond-the-paper.md").read_text()
    reports = {
        env: (ROOT / f"docs/reports/data/cpu/quick_extended_{env}/report.md").read_text()
        for env in ("point_mass", "point_mass_friction")
    }

    def report_cells(report, section, name):
        body = report[report.index(section) :]
        line = next(x for x in body.splitlines() if x.startswith(f"| {name} |"))
        cells = [c.strip() for c in line[len(f"| {name} |") :].strip().strip("|").split("|")]
        return [cells[0], cells[3]]  # k = 1 and k = 8 (shots 1, 2, 4, 8)

    checked = 0
    for heading, section in (
        ("## Quick-preset results", "## Normalised score"),
        ("## EPIC beside Table 1", "## EPIC"),
    ):
        body = doc[doc.index(heading) :]
        body = body[: body.index("\n## ", 3)]
        for line in body.splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) != 5 or cells[0] in ("algorithm", "---"):
                continue
            want = report_cells(reports["point_mass"], section, cells[0])
            want += report_cells(reports["point_mass_friction"], section, cells[0])
            assert cells[1:] == want, (heading, cells)
            checked += 1
    assert checked == 12


def test_beyond_the_paper_variant_table_is_the_stored_runs():
    doc = (ROOT / "docs" / "reports" / "beyond-the-paper.md").read_text()
    body = doc[doc.index("## Which r̂, and r̂ for attention") :]
    body = body[: body.index("\n## ")]
    checked = 0
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[1].startswith("quick_"):
            continue
        name = "Meta-Attention" if cells[0].startswith("Meta-Attention") else "Meta-RNN-reward"
        report = (ROOT / f"docs/reports/data/cpu/{cells[1]}/report.md").read_text()
        row = [c.strip() for c in _score_row(report, name).strip("|").split("|")]
        assert cells[2:] == [row[0], row[3]], cells
        checked += 1
    assert checked == 4


def _table_after(text: str, marker: str) -> list[list[str]]:
    """The cells of the first table after ``marker`` (its header and rule left out)."""
    body = text[text.index(marker) :]
    lines = body[body.index("\n|") + 1 :].split("\n\n")[0].splitlines()
    return [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines[2:]]


def test_beyond_the_paper_h200_grid_tables_are_the_stored_reports():
    """The six-algorithm paper-preset tables of docs/reports/beyond-the-paper.md are the run24
    reports' cells: scores and IQM, adaptation speed, first vs last episode, EPIC and Table 1."""
    doc = (ROOT / "docs" / "reports" / "beyond-the-paper.md").read_text()
    doc = doc[doc.index("## Paper preset, both envs, all six on one H200") :]
    doc = doc[: doc.index("\n## ", 3)]
    rep = {
        env: (ROOT / "docs" / "reports" / "data" / "gpu" / run / "report.md").read_text()
        for env, run in SIX.items()
    }

    def row(report, marker, name):
        return next(r for r in _table_after(report, marker) if r[0] == name)[1:]

    def strip_best(cell):
        return cell.replace("best ", "")

    def mean_std(cell):  # "382.77 ± 73.78 (278.09)" -> "382.77 ± 73.78"
        return cell.split(" (")[0]

    names = [*NAMES.values(), *BEYOND]
    tables = {
        "Normalised score (1 = the optimum": lambda e, n: [
            strip_best(row(rep[e], "## Normalised score", n)[0]),
            strip_best(row(rep[e], "## Normalised score", n)[4]),
            row(rep[e], "Interquartile mean", n)[0],
        ],
        "Adaptation speed, k = 1": lambda e, n: row(rep[e], "## Adaptation speed", n),
        "EPIC distance of the adapted base reward": lambda e, n: [
            *[row(rep[e], "## EPIC", n)[i] for i in (0, 4)],
            *[mean_std(c) for c in row(rep[e], "## Table 1", n)],
        ],
    }
    for marker, want in tables.items():
        rows = {r[0]: r[1:] for r in _table_after(doc, marker)}
        assert sorted(rows) == sorted(names), marker
        for n in names:
            assert rows[n] == want("point_mass", n) + want("point_mass_friction", n), (marker, n)
    firsts = _table_after(doc, "First vs last episode of the evaluation trial")
    fr = rep["point_mass_friction"]
    for i, name in enumerate(("Meta-RNN", *BEYOND)):
        got = [r[1 + i] for r in firsts]
        want = [" → ".join(r[1:]) for r in _table_after(fr, f"**{name}**")]
        assert got == want, name


@pytest.mark.parametrize("env", ["point_mass", "point_mass_friction"])
def test_the_quick_preset_tables_are_the_stored_reports(env):
    """docs/reports/results-point-mass.md's quick-preset score table of ENV is the score table of
    docs/reports/data/cpu/quick_seven_ENV/report.md, row for row."""
    doc = (ROOT / "docs" / "reports" / "results-point-mass.md").read_text()
    section = doc[doc.index("## Results (quick preset") : doc.index("## Results (paper preset")]
    folder = f"docs/reports/data/cpu/quick_seven_{env}/"
    part = section[section.index(folder) :]
    report = (ROOT / folder / "report.md").read_text()
    scores = report[report.index("## Normalised score") :]
    rows = [r for r in scores.split("\n\n")[1].splitlines() if r.startswith("| ")][2:]
    for row in rows:
        assert row in part, (env, row)


def test_the_options_table_in_fidelity_is_the_stored_sweep():
    """docs/reports/fidelity.md's full options table is docs/reports/data/validation/
    quick_point_mass/table.md (what ``validate.py --table-only`` writes), row for row."""
    doc = (ROOT / "docs" / "reports" / "fidelity.md").read_text()
    table = (ROOT / "docs/reports/data/validation/quick_point_mass/table.md").read_text()
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("| option")]
    assert len(rows) > 20
    start = doc.index("The full table (`docs/reports/data/validation/quick_point_mass/table.md`")
    section = doc[start:].split("\n\n## ")[0].split("\n\n### ")[0]  # up to the next heading
    copied = [r for r in section.splitlines() if r.startswith("| ")]
    assert copied[2:] == rows[1:], "rerun validate.py --table-only and copy its table here"


def test_every_stored_validation_table_is_quoted_in_the_docs():
    """Each validation sweep's table.md (what ``validate.py`` writes) is quoted row for row on
    some docs page, so no choice rests on a number the docs do not show as stored."""
    docs = "\n".join(
        p.read_text() for p in (ROOT / "docs").rglob("*.md") if "reports/data" not in str(p)
    )
    folders = sorted((ROOT / "docs/reports/data/validation").iterdir())
    assert len(folders) >= 5
    for folder in folders:
        table = (folder / "table.md").read_text().splitlines()
        rows = [r for r in table if r.startswith("| ") and not r.startswith("| option")]
        assert rows, folder.name
        missing = [r for r in rows if r not in docs]
        assert not missing, (folder.name, missing[:2])

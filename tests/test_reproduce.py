"""``dmptools reproduce``: the whole plan at the test scale, reuse, a kill and a restart, bad options,
and the runner's bookkeeping."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import dmptools
from dmptools.cli import app
from dmptools.experiments import ReproduceError, plan, reproduce
from dmptools.experiments.runner import Step, keys, order, run_plan


def tables(md: str) -> list[list[list[str]]]:
    """Every Markdown table of ``md`` as rows of cells; checks that each is well formed."""
    found, rows = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            assert line.endswith("|"), line
            rows.append([c.strip() for c in line.strip("|").split("|")])
        elif rows:
            assert len(rows) >= 3, rows
            assert set("".join(rows[1])) <= {"-"}, f"no separator row under {rows[0]}"
            assert all(len(r) == len(rows[0]) for r in rows), rows
            found.append(rows)
            rows = []
    return found


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    events = []
    n_steps = len({s.name for s in plan("test", amnist=None)[2]})
    report = reproduce(out, "test", amnist=None, jobs=2, events=lambda kind, step, **i: events.append((kind, step, i)))
    return out, report.read_text(), events, n_steps


def test_the_test_scale_runs_end_to_end_and_its_tables_parse(finished):
    out, md, events, n_steps = finished
    found = tables(md)
    # the summary; two for Table 2.1, three for Table 2.5, three for Table 3.2 (its GP models), one for each of
    # the other five; a table of checks each
    assert len(found) == 15 + 9
    summary = found[0]
    assert [r[0].split("](")[0].lstrip("[") for r in summary[2:4]] == [
        "Table 2.1: robustness of the architectures to noise",
        "Table 2.2: parameter loss vs trajectory loss on s-MNIST"]
    t22 = next(t for t in found if t[0][:3] == ["data", "network", "loss"])
    dmptools_col = [r[3] for r in t22[2:4]]
    assert all(float(c.split(" ± ")[0]) > 0 for c in dmptools_col)
    assert t22[4][3].startswith("paired t(")
    checks = [t for t in found if t[0] == ["claim", "outcome", "statistic", "replicate unit (n)"]]
    assert len(checks) == 9 and all(r[1].strip("*") in ("held", "tendency", "not reproduced", "nothing to compare")
                                    for t in checks for r in t[2:])
    for fig in ("steps/eval-cimednet-trajectory/overlay.png", "steps/throwing-gpr/gpr.png"):
        assert f"]({fig})" in md and (out / fig).stat().st_size > 1000
    report = json.loads((out / "report.json").read_text())
    assert set(report["experiments"]) == {"table-2.1", "table-2.2", "table-2.3", "table-2.4", "table-2.5", "table-3.1",
                                          "table-3.2", "fig-3.10", "fig-3.14"}
    sizes = next(t for t in found if t[0][:3] == ["size", "CIMEDNet+", "VIMEDNet"])
    assert [r[0] for r in sizes[2:]] == ["60 x 60", "120 x 120"] and sizes[3][3] == "/"
    assert all(isinstance(v["held"], bool) for v in report["experiments"].values())
    started = [s.name for k, s, _ in events if k == "start"]
    assert len(started) == len(set(started)) == n_steps  # shared steps (datasets, runs) run once
    # which code ran the steps: every marker records it, the report counts them and says so
    assert sorted(n for steps in report["step_commits"].values() for n in steps) == sorted(set(started))
    assert ("Every step ran at commit" in md) == (len(report["step_commits"]) == 1)


def test_a_second_run_does_no_work_and_gives_the_same_report(finished):
    out, md, _, n_steps = finished
    events = []
    reproduce(out, "test", amnist=None, events=lambda kind, step, **i: events.append((kind, i)))
    assert events == [("plan", {"todo": [], "reused": n_steps})]
    assert (out / "report.md").read_text() == md


def _started(out: Path, log: Path) -> tuple[subprocess.Popen, Path]:
    """`dmptools reproduce --scale test --out OUT` in a child process, once a step is done.
    The child imports the dmptools this test imports (installed, or the source tree with its extension)
    and runs beside OUT, where no ../shared/data/amnist is found: its plan is the one of
    ``reproduce(out, "test", amnist=None)`` (with a-MNIST the step done first may be one that plan lacks)."""
    env = {**os.environ, "PYTHONPATH": str(Path(dmptools.__file__).parents[1])}
    with open(log, "w") as f:
        proc = subprocess.Popen([sys.executable, "-m", "dmptools", "reproduce", "--scale", "test", "--out", str(out)],
                                env=env, stdout=f, stderr=subprocess.STDOUT, cwd=out.parent)
    done = lambda: any((out / "steps").glob("*/step.json"))  # whichever step the scheduler ran first
    deadline = time.time() + 600  # a guard against a hung child, not a timing: a loaded machine is slow
    while not done() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert done(), f"no step finished: {log.read_text()[-2000:]}"
    return proc, log


def test_a_killed_run_restarts_and_completes_with_the_same_report(finished, tmp_path):
    _, md, _, n_steps = finished
    out = tmp_path / "killed"
    proc, _ = _started(out, tmp_path / "child.log")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "report.md").exists()
    events = []
    reproduce(out, "test", amnist=None, events=lambda kind, step, **i: events.append((kind, i)))
    plan_info = events[0][1]
    assert plan_info["reused"] >= 1 and len(plan_info["todo"]) < n_steps
    assert (out / "report.md").read_text() == md


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return "\tZ" not in Path(f"/proc/{pid}/status").read_text().split("State:")[1][:4]
    except (OSError, IndexError):
        return False


def test_sigterm_stops_the_workers_and_a_restart_gives_the_same_report(finished, tmp_path):
    """SIGTERM while steps run: the command exits (128 + 15) without waiting for them, none of
    its workers survives it, and the restarted run completes with the same report and no
    temporary file anywhere."""
    _, md, _, _ = finished
    out = tmp_path / "terminated"
    proc, log = _started(out, tmp_path / "child.log")
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 128 + signal.SIGTERM, log.read_text()[-2000:]
    # The pool's workers are killed before the exit; its helpers (a forkserver, the resource
    # tracker) leave when they read the end of their pipe from the dead parent, a moment later.
    deadline = time.time() + 30
    while any(_alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.05)
    assert workers and not any(_alive(w) for w in workers), [Path(f"/proc/{w}/cmdline").read_bytes()
                                                             for w in workers if _alive(w)]
    assert reproduce(out, "test", amnist=None).read_text() == md
    assert not [p for p in out.rglob("*.tmp")]


@pytest.mark.parametrize("args, message", [
    (["--only", "table-9"], "unknown experiment(s) table-9"),
    (["--scale", "huge"], "unknown scale 'huge'"),
    (["--scale", "demo", "--only", "fig-3.10"], "fig-3.10 has no demo scale"),
    (["--amnist", "/nonexistent"], "does not hold the a-MNIST files"),
])
def test_bad_options_get_one_line_errors(tmp_path, args, message):
    r = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "o"), *args])
    assert r.exit_code == 1 and message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()  # refused before anything is created


def test_an_unwritable_out_is_refused_before_any_work(tmp_path):
    (tmp_path / "file").write_text("x")
    r = CliRunner().invoke(app, ["reproduce", "--scale", "test", "--out", str(tmp_path / "file")])
    assert r.exit_code == 1 and "exists and is not a directory" in r.output
    assert (tmp_path / "file").read_text() == "x"


def test_amnist_transfer_is_skipped_without_the_data():
    chosen, skipped, _ = plan("demo", amnist=None)
    assert "amnist-transfer" not in chosen and skipped == ["amnist-transfer: needs --amnist DIR"]
    chosen, _, steps = plan("demo", amnist=None)
    assert {"train-cimednet-parameter", "train-cimednet-trajectory", "throwing-gpr"} <= {s.name for s in steps}


def test_keys_follow_the_configuration_and_what_a_step_reads():
    a = Step("a", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 1}})
    b = Step("b", "judge", {"x": "@a/data.npz"})
    k1 = keys([a, b])
    k2 = keys([Step("a", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 2}}), b])
    assert k1["a"] != k2["a"] and k1["b"] != k2["b"]  # a change upstream redoes what reads from it
    assert keys([b, a]) == k1
    with pytest.raises(ReproduceError, match="not in the plan"):
        keys([b])
    with pytest.raises(ReproduceError, match="two different steps"):
        keys([a, Step("a", "digits", {"variant": "gray", "settings": {"n_per_digit": 1}})])


def test_a_kinds_version_changes_its_keys_and_no_other(monkeypatch):
    """A step kind whose code changed its results (steps.VERSIONS) gets new keys, and so does what
    reads from it; the keys of other kinds stay as they were."""
    from dmptools.experiments import steps

    a = Step("a", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 1}})
    b = Step("b", "judge", {"x": "@a/data.npz"})
    c = Step("c", "throwing-data", {"per_metre": 4})
    before = keys([a, b, c])
    monkeypatch.setitem(steps.VERSIONS, "judge", 7)
    after = keys([a, b, c])
    assert after["b"] != before["b"] and after["a"] == before["a"] and after["c"] == before["c"]
    monkeypatch.setitem(steps.VERSIONS, "digits", 2)
    assert keys([a, b, c])["a"] != before["a"] and keys([a, b, c])["b"] != after["b"]


def test_a_failed_step_stops_its_dependents_and_the_rest_finish(tmp_path):
    good = Step("good", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 3, "digits": [0]}})
    bad = Step("bad", "digits", {"variant": "no-such-variant", "settings": {"n_per_digit": 1}})
    after = Step("after", "judge", {"input": "@bad/data.npz"})
    events = []
    with pytest.raises(ReproduceError, match="step bad failed: ValueError: unknown variant") as e:
        run_plan([good, bad, after], tmp_path, jobs=2, events=lambda kind, step, **i: events.append((kind, step.name
                                                                                                    if step else None)))
    assert "step after failed: a step it reads from failed" in str(e.value)
    assert ("done", "good") in events and ("start", "after") not in events
    assert (tmp_path / "steps" / "good" / "step.json").is_file()
    # a stale or half-written step is redone, a finished one reused
    (tmp_path / "steps" / "good" / "leftover").write_text("x")
    json_path = tmp_path / "steps" / "good" / "step.json"
    marker = json.loads(json_path.read_text())
    json_path.write_text(json.dumps({**marker, "key": "stale"}))
    res = run_plan([good], tmp_path, jobs=1)
    assert res["good"] == {"samples": 3} and not (tmp_path / "steps" / "good" / "leftover").exists()


@pytest.mark.parametrize("scale", ["test", "demo", "reduced", "full"])
def test_a_physical_loss_trains_at_least_half_of_every_run(scale):
    """Pretraining with the parameter loss (2.5.2) never takes over a run whose table is about the
    trajectory or path loss (the reduced Tables 2.4 / 2.5 once trained 39 of 40 epochs on it)."""
    from dmptools.experiments import EXPERIMENTS, SCALES

    trains = [s for e in EXPERIMENTS.values() if scale in e.scales
              for s in e.steps(SCALES[scale], {"amnist": "amnist"}) if s.kind == "train"]
    physical = [s.config for s in trains if s.config["loss"] in ("trajectory", "path")]
    assert physical and all(0 < c["pretrain_epochs"] <= c["epochs"] // 2 for c in physical)
    assert all(s.config["pretrain_epochs"] == 0 for s in trains if s.config["loss"] == "parameter")


def test_the_natural_transfer_target_is_judged_on_the_mean_over_seeds():
    """One five-epoch classifier varies by about two points between seeds: the report gives mean and
    spread over the scale's seeds, and the 95 % targets (real 3s and 5s, generated s-MNIST digits)
    hold on the mean, not on seed 0."""
    from dmptools.experiments import SCALES
    from dmptools.experiments.realwriting import natural_report

    sc = SCALES["reduced"]

    def results(natural_35: list[float], smnist: float = 0.98) -> dict:
        held_out = lambda m: {"real_handwriting": {"groups": {"held-out": {"network": {"mean": m, "std": 2.5}}}}}
        res = {"eval-amnist": held_out(4.0), "eval-amnist-natural": held_out(2.9)}
        for style, accs in (("s-mnist", [0.5] * len(natural_35)), ("natural", natural_35)):
            for seed, a in zip(sc.transfer.seeds, accs, strict=True):
                res[f"classifier-transfer-{style}-{seed}"] = {
                    "train_images": 14000, "amnist_3": a, "amnist_5": a, "amnist_3_5": a, "smnist_test": smnist}
        return res

    above = natural_report(results([0.927, 0.970, 0.963, 0.942, 0.961]), sc, {})
    assert above.held is True
    natural_row = next(r for t in tables(above.markdown) for r in t if r[0] == "natural")
    assert natural_row[3] == "95.3 ± 1.8 %" and "natural 92.7, 97.0, 96.3, 94.2, 96.1 %" in above.markdown
    assert natural_report(results([0.96, 0.94, 0.94, 0.94, 0.94]), sc, {}).held is False
    # the natural family must still read the s-MNIST family's digits
    assert natural_report(results([0.927, 0.970, 0.963, 0.942, 0.961], smnist=0.81), sc, {}).held is False


def test_the_longest_chain_of_work_starts_first():
    """A cheap dataset that a long training reads from goes before a costlier step that nothing reads."""
    from dmptools.experiments.runner import critical_chains

    data = Step("data", "digits", {}, cost=0.2)
    long = Step("train", "train", {"data": "@data/data.npz"}, cost=3.0)
    alone = Step("alone", "judge", {}, cost=1.0)
    chain = critical_chains(order([data, long, alone]))
    assert chain == {"data": 3.2, "train": 3.0, "alone": 1.0}


def test_the_real_handwriting_targets_are_judged_on_the_held_out_digits():
    """Each of the project's four targets can fail on its own; the 3s and 5s never decide."""
    from dmptools.experiments.realwriting import real_targets

    def result(mean=1.0, worst=1.9, ratio=2.1, legible=0.9, ceiling=0.93):
        by_label = {str(d): {"mean": 1.0} for d in range(10)}
        by_label["8"] = {"mean": worst}
        by_label["3"] = {"mean": 5.0}  # a training digit: not a held-out one
        group = {"network": {"mean": mean}, "baseline_over_network": ratio,
                 "legible_over_ceiling": legible / ceiling}
        return {"errors": {"by_label": by_label}, "real_handwriting": {"groups": {"held-out": group}}}

    assert all(real_targets(result()).values())
    for kw, key in ((dict(mean=1.3), "mean"), (dict(worst=2.2), "every digit"), (dict(ratio=1.3), "over template"),
                    (dict(legible=0.8), "of ceiling")):
        met = real_targets(result(**kw))
        assert met[key] is False and sum(not v for v in met.values()) == 1, kw


def test_the_refined_benchmark_step_adds_refinement_and_leaves_the_other_evaluations_as_they_were():
    """Where users meet the model (``eval predict``) its movements are refined on the ink: the
    benchmark measures that too, as one more step; the existing evaluations keep their keys."""
    from dmptools.evaluation.refine import RefineSettings
    from dmptools.experiments import EXPERIMENTS, SCALES

    for name in ("amnist-transfer", "pretrained-model"):
        steps = {s.name: s for s in EXPERIMENTS[name].steps(SCALES["reduced"], {"amnist": "amnist"})}
        refined, plain = steps["eval-amnist-natural-refined"], steps["eval-amnist-natural"]
        assert refined.config == {**plain.config, "refine": RefineSettings().to_dict()}
        assert [n for n, s in steps.items() if "refine" in s.config] == [refined.name]
    natural = EXPERIMENTS["natural-transfer"].steps(SCALES["reduced"], {"amnist": "amnist"})
    assert not any("refine" in s.config for s in natural)  # its report reads the networks alone


def test_the_real_handwriting_report_judges_the_refined_movements():
    """The amnist-transfer section prints the network, its refined movements and the s-MNIST network,
    and holds only where the refined movements (what ``eval predict`` writes) meet every target."""
    from dmptools.experiments import SCALES
    from dmptools.experiments.realwriting import amnist_report

    def evaluation(mean: float, ratio: float, zeros: float) -> dict:
        digits = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
        group = lambda title, m: {"title": title, "n": 10, "network": {"mean": m, "std": 0.5},
                                  "baseline": {"mean": m * ratio, "std": 0.5}, "baseline_over_network": ratio,
                                  "wilcoxon": {"p": 1e-9}, "legible": 0.9, "ceiling": 0.93,
                                  "legible_over_ceiling": 0.9 / 0.93}
        by = {str(d): {"n": 10, "mean": zeros if d == 0 else mean, "std": 0.5} for d in digits}
        return {"errors": {"by_label": by},
                "legibility": {"by_label": {str(d): {"predicted": 0.9, "test": 0.93} for d in digits}},
                "real_handwriting": {"groups": {"held-out": group("held-out digits", mean),
                                                "3-and-5": group("test 3s and 5s", 0.6)},
                                     "baseline_by_label": {str(d): 2.4 for d in digits}}}

    sc = SCALES["reduced"]
    res = {"eval-amnist-natural": evaluation(1.3, 1.3, 2.3), "eval-amnist": evaluation(4.0, 0.5, 4.0)}
    good = amnist_report({**res, "eval-amnist-natural-refined": evaluation(1.1, 2.2, 1.9)}, sc, {})
    assert good.held is True
    assert "Targets on the held-out digits (natural): mean not met, every digit not met" in good.markdown
    rows = {r[0]: r for t in tables(good.markdown) for r in t}
    assert rows["0"][2:5] == ["2.300 ± 0.500 (90 %)", "1.900 ± 0.500 (90 %)", "4.000 ± 0.500 (90 %)"]
    bad = amnist_report({**res, "eval-amnist-natural-refined": evaluation(1.1, 2.2, 2.1)}, sc, {})
    assert bad.held is False and "(natural, refined on the ink): mean met, every digit not met" in bad.markdown
    assert "by writing direction" not in good.markdown  # results from before the split have none
    refined = evaluation(1.1, 2.2, 1.9)
    split = {"n": 10, "other_way": 0.3, "same_way_mean": 0.9, "other_way_mean": 4.5}
    refined["real_handwriting"]["groups"]["held-out"]["direction"] = split
    refined["real_handwriting"]["direction_by_label"] = {"0": split, "1": {**split, "other_way": 0.0,
                                                                           "other_way_mean": None}}
    split_rows = {r[0]: r for t in tables(amnist_report({**res, "eval-amnist-natural-refined": refined}, sc,
                                                        {}).markdown) for r in t if len(r) == 5}
    assert split_rows["held-out digits"][1:] == ["10", "30.0 %", "0.900", "4.500"]
    assert split_rows["1"][2:] == ["0.0 %", "0.900", "n/a"]


def test_the_table_2_2_amnist_experiment_shares_its_cell_with_table_2_2_and_varies_the_rest():
    from dmptools.experiments import EXPERIMENTS, SCALES

    sc, ctx = SCALES["reduced"], {"amnist": "amnist"}
    steps = {s.name: s for s in EXPERIMENTS["table-2.2-amnist"].steps(sc, ctx)}
    table = {s.name: s for s in EXPERIMENTS["table-2.2"].steps(sc, ctx)}
    shared = set(steps) & set(table)
    # Table 2.2 has the same three seeds at this scale: its a-MNIST runs are the source / human cell
    assert shared == {"amnist35"} | {f"{kind}-cimednet-{loss}-amnist35{suffix}" for kind in ("train", "eval")
                                     for loss in ("parameter", "trajectory") for suffix in ("", "-seed1", "-seed2")}
    assert all(steps[n] == table[n] for n in shared)  # the same definition: run once
    data = {n: s.config for n, s in steps.items() if s.kind == "amnist"}
    assert {(c.get("split_by", "source"), c.get("timing", "human")) for c in data.values()} == {
        ("source", "human"), ("source", "common"), ("copy", "human"), ("copy", "common")}
    trains = [s.config for s in steps.values() if s.kind == "train"]
    assert len(trains) == 4 * 2 * 3 and {c["seed"] for c in trains} == {0, 1, 2}
    assert all(c["model"] == "cimednet" for c in trains)


def test_the_table_2_2_amnist_report_names_the_factor_that_reverses_the_ordering():
    """Synthetic seed means: the trajectory loss loses by 1 px wherever the people's timing is kept
    and wins by 0.1 px under one common timing, whatever the split."""
    from dmptools.experiments import SCALES
    from dmptools.experiments.chapter2 import amnist35_step, amnist_2x2_report, cell_runs

    sc, ctx = SCALES["reduced"], {"amnist": "amnist"}
    res, rng = {}, np.random.default_rng(0)
    for split_by in ("source", "copy"):
        for timing in ("human", "common"):
            data = amnist35_step(ctx, split_by, timing).name
            for loss in ("parameter", "trajectory"):
                for k in cell_runs(sc, data, loss):
                    gap = (1.0 if timing == "human" else -0.1) if loss == "trajectory" else 0.0
                    res[k] = {"errors": {"overall": {"mean": 0.8 + gap + rng.normal(0, 0.01)}}}
    s = amnist_2x2_report(res, sc, ctx)
    assert s.held is None
    assert "by source image, the people's timing: the parameter loss wins" in s.markdown
    assert "by copy, one common timing: the trajectory loss wins" in s.markdown
    assert "Factors that change the difference (p < 0.05): the timing." in s.markdown
    (table,) = tables(s.markdown)
    assert len(table) == 2 + 4 and all(r[5].startswith("t(2) = ") for r in table[2:])


def test_symbolic_links_in_out_never_reach_outside(tmp_path):
    """A lock file or a steps folder that is a symbolic link to something elsewhere is refused, and a
    step folder that is one is replaced by a folder of its own: nothing outside OUT changes."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("keep me")
    step = Step("good", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 2, "digits": [0]}})

    out = tmp_path / "lock"
    out.mkdir()
    (out / ".lock").symlink_to(outside / "precious.txt")
    with pytest.raises(ReproduceError, match="is a symbolic link"):
        reproduce(out, "test", only=["table-3.1"], amnist=None)
    out = tmp_path / "steps"
    (out).mkdir()
    (out / "steps").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ReproduceError, match="must be a folder of its own"):
        run_plan([step], out, jobs=1)
    out = tmp_path / "step"
    (out / "steps").mkdir(parents=True)
    (out / "steps" / "good").symlink_to(outside, target_is_directory=True)
    assert run_plan([step], out, jobs=1)["good"] == {"samples": 2}
    assert not (out / "steps" / "good").is_symlink() and (out / "steps" / "good" / "data.npz").is_file()
    assert sorted(p.name for p in outside.iterdir()) == ["precious.txt"]
    assert (outside / "precious.txt").read_text() == "keep me"


def test_a_damaged_marker_is_redone_and_a_fork_storm_refused(tmp_path):
    step = Step("good", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 2, "digits": [0]}})
    run_plan([step], tmp_path, jobs=1)
    marker = tmp_path / "steps" / "good" / "step.json"
    doc = json.loads(marker.read_text())
    def kinds() -> list[str]:
        events = []
        assert run_plan([step], tmp_path, jobs=1, events=lambda kind, s, **i: events.append(kind))["good"] == {
            "samples": 2}
        return events

    for damaged in (["not", "a", "result"], {}, {"samples": "two"}):  # the last two: the key intact, the digest not
        marker.write_text(json.dumps({**doc, "result": damaged}))
        assert "start" in kinds(), damaged  # redone, not reported from the damaged marker
    assert "start" not in kinds()  # an intact marker is reused
    del doc["result_sha256"]  # a marker of an older version, without its digest: reused as it is
    marker.write_text(json.dumps(doc))
    assert "start" not in kinds()
    r = CliRunner().invoke(app, ["reproduce", "--scale", "test", "--jobs", "1000", "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and "jobs must be a whole number from 1 to" in r.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, option", [
    (["eval", "run", "r", "--data", "d.npz", "--threads", "2147483648"], "threads"),
    (["eval", "compare", "a", "b", "--data", "d.npz", "--threads", "100000"], "threads"),
    (["train", "--data", "d.npz", "--model", "cimednet", "--out", "r", "--threads", "100000"], "threads"),
    (["throw-rl", "augment", "--data", "d", "--latent", "l", "--out", "o", "--jobs", "1000"], "jobs"),
])
def test_parallelism_far_beyond_the_cores_is_refused_before_any_work(tmp_path, args, option):
    """Thousands of threads or workers are a segfault or a fork storm, not speed (issue 21)."""
    import os

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        r = CliRunner().invoke(app, args)
    finally:
        os.chdir(cwd)
    assert r.exit_code != 0 and f"{option} must be a whole number from" in " ".join(r.output.split())
    assert not any(tmp_path.iterdir())


def _ray_worker_of(step: str) -> int | None:
    """The pid of the Ray worker process running step ``step`` (its task is named dmptools-<step>)."""
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and f"dmptools-{step}".encode() in (proc / "cmdline").read_bytes():
                return int(proc.name)
        except OSError:
            continue
    return None


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs for the tests of ``--executor ray``."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_the_ray_executor_gives_the_same_report_and_reuses_every_step(finished, ray_cluster, tmp_path):
    _, md, _, n_steps = finished
    out = tmp_path / "ray"
    assert reproduce(out, "test", amnist=None, jobs=2, executor="ray").read_text() == md
    events = []
    reproduce(out, "test", amnist=None, executor="ray", events=lambda kind, step, **i: events.append((kind, i)))
    assert events == [("plan", {"todo": [], "reused": n_steps})]


def _kill_when_running(step: str, stop: list) -> None:
    deadline = time.time() + 300  # a guard against a hung test, not a timing
    while time.time() < deadline and not stop:
        pid = _ray_worker_of(step)
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
            stop.append("killed")
            return
        time.sleep(0.02)


@pytest.mark.parametrize("retries", [2, 0])
def test_a_step_killed_on_a_ray_worker_is_retried_or_reported(ray_cluster, tmp_path, monkeypatch, retries):
    """The worker running a step dies half way: Ray runs the step again in an emptied folder, or,
    with no retries left, the step is reported failed and has no marker (never half-written)."""
    import threading

    from dmptools.experiments import executors

    monkeypatch.setattr(executors, "RAY_RETRIES", retries)
    step = Step("slow", "digits", {"variant": "s-mnist", "settings": {"n_per_digit": 300}})
    stop: list = []
    killer = threading.Thread(target=_kill_when_running, args=("slow", stop))
    killer.start()
    try:
        if retries:
            res = run_plan([step], tmp_path, jobs=1, executor="ray")
            assert res["slow"] == {"samples": 3000}
            assert (tmp_path / "steps" / "slow" / "step.json").is_file()
        else:
            with pytest.raises(ReproduceError, match="step slow failed: .*(Crash|died|Died)"):
                run_plan([step], tmp_path, jobs=1, executor="ray")
            assert not (tmp_path / "steps" / "slow" / "step.json").exists()
    finally:
        stop.append("done")
        killer.join()
    assert stop[0] == "killed"  # the step's worker was killed while it ran


def test_executor_options_are_checked_before_any_work(tmp_path):
    for kwargs, message in (({"executor": "slurm"}, "unknown executor"), ({"address": "auto"}, "--executor ray"),
                            ({"gpus": 1.0}, "--executor ray"), ({"executor": "ray", "gpus": -1.0}, "GPUs")):
        with pytest.raises(ReproduceError, match=message):
            reproduce(tmp_path / "o", "test", amnist=None, **kwargs)
        assert not (tmp_path / "o").exists()

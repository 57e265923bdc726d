"""docs/results.md's reduced section against the committed report it summarises: it holds the
report's digest, the report's verdicts are those of its report.json, and every number in the
notes after the digest is one of the report's sections the note is about."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from dmptools.experiments.digest import (BEGIN, END, digest, digest_in, figures_as_text, sections, splice,
                                         summary_results)
from dmptools.experiments.reproduction import verdict

DOCS = Path(__file__).resolve().parents[1] / "docs"
REPORT = "docs/reduced/report.md"
NUMBER = re.compile(r"(?<![\w.])-?\d+\.\d+(?![\w.])")


def _reduced() -> str:
    return (DOCS / "results.md").read_text(encoding="utf-8").split("## Reduced scale", 1)[1]


def _report() -> str:
    return (DOCS / "reduced" / "report.md").read_text(encoding="utf-8")


def test_the_docs_hold_the_digest_of_the_committed_report():
    held = digest_in(_reduced(), REPORT)
    assert held == digest(_report(), "reduced/report.md")
    assert BEGIN.format(path=REPORT, link="reduced/report.md") in _reduced()


def test_the_reports_verdicts_are_its_json():
    report = _report()
    meta = json.loads((DOCS / "reduced" / "report.json").read_text(encoding="utf-8"))
    results, parts = summary_results(report), sections(report)
    assert list(results) == list(parts) == list(meta["experiments"]) and len(results) == 12
    for name, e in meta["experiments"].items():
        line = verdict(e["held"], [c["outcome"] for c in e["checks"]])
        assert results[name] == line, name
        assert f"Result ({e['claim']}): {line}." in parts[name], name
        for c in e["checks"]:  # each check's row, as the report prints it
            shown = f"**{c['outcome']}**" if c["outcome"] == "not reproduced" else c["outcome"]
            assert f"| {c['claim']} | {shown} | {c['statistic']} |" in report, c["claim"]


# The experiments each note is about, by the name it starts with
NOTE_SECTIONS = {"Table 2.1": ["table-2.1"], "Table 2.2": ["table-2.2", "table-2.2-amnist"], "Table 2.3": ["table-2.3"],
                 "Tables 2.4 and 2.5": ["table-2.4", "table-2.5"],
                 "Real handwriting": ["amnist-transfer", "natural-transfer"],
                 "Table 3.1": ["table-3.1", "table-3.2"], "Fig. 3.10": ["fig-3.10"], "Fig. 3.14": ["fig-3.14"]}


def _notes() -> dict[str, str]:
    """The notes after the digest, by the name in bold they start with."""
    text = _reduced().split(END, 1)[1]
    return {m.group(1): m.group(2) for m in re.finditer(r"^- \*\*(.+?)\*\*(.*?)(?=^- \*\*|\Z)", text, re.M | re.S)}


def test_every_number_of_the_notes_is_in_the_sections_it_is_about():
    notes, found = _notes(), sections(_report())
    assert set(notes) == set(NOTE_SECTIONS)
    count = 0
    for name, text in notes.items():
        known = set(NUMBER.findall("\n".join(line for s in NOTE_SECTIONS[name] for line in found[s])))
        numbers = NUMBER.findall(text)
        count += len(numbers)
        assert [x for x in numbers if x not in known] == [], name
    assert count > 30


def test_a_changed_report_no_longer_matches(tmp_path):
    """The check can fail: one changed number of the report changes its digest, and a page
    without the markers is refused."""
    report = _report()
    row = next(x for x in report.splitlines() if x.startswith("| CIMEDNet (End-to-End) |"))  # Table 2.1's
    changed = report.replace(row, NUMBER.sub(lambda m: f"{float(m.group(0)) + 0.001:.3f}", row, count=1), 1)
    assert changed != report
    assert digest(changed, "reduced/report.md") != digest_in(_reduced(), REPORT)
    with pytest.raises(ValueError, match="no digest of"):
        digest_in("# a page without one", REPORT)


def _folder(path: Path, md: str, meta: dict) -> Path:
    path.mkdir()
    (path / "report.md").write_text(md, encoding="utf-8")
    (path / "report.json").write_text(json.dumps(meta), encoding="utf-8")
    return path


@pytest.mark.parametrize("name", ["fig-3.10", "table-2.2"])  # the report's last section, and one between
def test_splice_puts_a_newer_runs_experiment_into_the_report(tmp_path, name):
    """A newer run's experiment replaces the report's: section, summary row, verdict, step times
    and the steps' commits; the other experiments stay as they were. Refused: an experiment not
    in both, one that leaves some of the newer report's out, and other seeds."""
    report, meta = _report(), json.loads((DOCS / "reduced" / "report.json").read_text(encoding="utf-8"))
    meta["step_commits"] = {"old": list(meta["step_seconds"])}
    section = sections(report)[name]
    text = "\n".join(section)
    current = summary_results(report)[name]
    other = "held" if current != "held" else "**did not hold**"
    as_text = next(x for x in section if x.startswith("*(figure "))
    label, path = as_text[len("*(figure "):].split(" in the run's folder")[0].split(": ", 1)
    newer = report.replace(text, text.replace(f"): {current}.", f"): {other}.").replace(
        as_text, f"![{label}]({path})"))
    row = next(x for x in report.splitlines() if x.startswith("| [") and f"](#{name})" in x)
    newer = newer.replace(row, row.replace(f"| {current} |", f"| {other} |"))
    changed = {**json.loads(json.dumps(meta)), "experiments": {name: {**meta["experiments"][name],
                                                                      "held": other == "held"}},
               "step_seconds": {"step-x": 1.0}, "step_commits": {"abc": ["step-x"]}, "commit": "abc"}
    base = _folder(tmp_path / "base", report, meta)
    new = _folder(tmp_path / "new", newer, changed)
    with pytest.raises(ValueError, match="'fig-3.11' is not in both reports|splice every experiment"):
        splice(base, new, ["fig-3.11"])
    seeds = _folder(tmp_path / "seeds", newer, {**changed, "seeds_per_cell": {}})
    with pytest.raises(ValueError, match="different seeds"):
        splice(base, seeds, [name])
    js = splice(base, new, [name])
    out = (base / "report.md").read_text(encoding="utf-8")
    assert summary_results(out)[name] == other and out != report
    assert out.endswith("\n\nThe compute time of every step is in report.json.\n")
    assert sections(out)[name] == sections(figures_as_text(newer, "results/reduced"))[name]
    assert as_text in out
    assert {k: v for k, v in sections(out).items() if k != name} == \
        {k: v for k, v in sections(report).items() if k != name}
    assert js["experiments"][name]["held"] is (other == "held") and js["step_seconds"]["step-x"] == 1.0
    assert js["step_commits"] == {"old": list(meta["step_seconds"]), "abc": ["step-x"]}
    assert js["spliced"] == [*meta.get("spliced", []), {"experiments": [name], "report_commit": "abc"}]
    assert json.loads((base / "report.json").read_text(encoding="utf-8")) == js


def test_splice_adds_an_experiment_the_report_lacks(tmp_path):
    """The report without its last experiment, spliced with it, is the report again."""
    report, meta = _report(), json.loads((DOCS / "reduced" / "report.json").read_text(encoding="utf-8"))
    name = list(sections(report))[-1]
    a = report.index(f'<a id="{name}"></a>\n')
    b = report.index("The compute time of every step")
    row = next(x for x in report.splitlines() if x.startswith("| [") and f"](#{name})" in x)
    without = (report[:a] + report[b:]).replace(row + "\n", "", 1)
    assert name not in summary_results(without) and name not in sections(without)
    less = {**meta, "experiments": {k: v for k, v in meta["experiments"].items() if k != name}}
    base = _folder(tmp_path / "base", without, less)
    only = {**meta, "experiments": {name: meta["experiments"][name]}}
    js = splice(base, _folder(tmp_path / "new", report, only), [name])
    assert (base / "report.md").read_text(encoding="utf-8") == report
    assert js["experiments"] == meta["experiments"] and list(js["experiments"])[-1] == name

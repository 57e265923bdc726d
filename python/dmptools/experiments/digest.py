"""Reports for the docs. The digest of a reproduction report that docs/results.md shows: the
report's summary table, then per experiment its own tables (not the dissertation's, not the
checks) and its result line, each linked to the report. Written between two markers, so that a
test can check that the docs hold the digest of the committed report, and that the report's
verdicts are its report.json's:

    python -m dmptools.experiments.digest docs/reduced/report.md --link reduced/report.md

``splice`` puts experiments of a newer run into a report (its sections, summary rows, verdicts
and step times), where the rest of the report's steps are not at hand to render it again:

    python -m dmptools.experiments.digest --splice results/new --only fig-3.10 docs/reduced
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from dmptools.fileio import write_atomic

__all__ = ["BEGIN", "END", "digest", "digest_in", "figures_as_text", "sections", "splice", "summary_results"]

BEGIN = "<!-- the digest of {path}: python -m dmptools.experiments.digest {path} --link {link} -->"
END = "<!-- end of the digest -->"
_ANCHOR = re.compile(r'^<a id="([^"]+)"></a>$')


def provenance(commits: dict[str, list[str]]) -> str:
    """The report's line on which code ran the steps ({commit: steps}): one commit, or several (a
    report of mixed code says so)."""
    if len(commits) == 1:
        return f"Every step ran at commit {next(iter(commits))}."
    return (f"**The steps ran at {len(commits)} commits**: "
            + "; ".join(f"{c} ({len(n)} steps)" for c, n in commits.items()) + ".")


_PROVENANCE = re.compile(r"^(Every step ran at commit .*|\*\*The steps ran at \d+ commits\*\*: .*)$", re.M)


def sections(report: str) -> dict[str, list[str]]:
    """The report's experiments, by anchor: each section's lines, its heading first."""
    out: dict[str, list[str]] = {}
    name = None
    for line in report.splitlines():
        m = _ANCHOR.match(line)
        if m:
            name = m.group(1)
            out[name] = []
        elif name is not None:
            if line.startswith("The compute time of every step"):
                break
            out[name].append(line)
    for name, lines in out.items():
        while lines and not lines[-1].strip():
            lines.pop()
        if not lines or not lines[0].startswith("## "):
            raise ValueError(f"section {name!r} of the report has no heading")
    return out


def summary_results(report: str) -> dict[str, str]:
    """The result column of the report's summary table, by anchor."""
    rows = re.findall(r"^\| \[[^\]]+\]\(#([^)]+)\) \| .* \| ([^|]+) \|$", report, flags=re.M)
    return {name: result.strip() for name, result in rows}


def _tables(lines: list[str]) -> list[str]:
    """The tables of one section that are results of the run: a table after a line "Dissertation:"
    (the publication's own) or whose header is a check's ("| claim | outcome |") is left out; the
    caption just before a table (a bold line, or a line ending in ":") is kept with it."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        if not lines[i].startswith("|"):
            i += 1
            continue
        j = i
        while j < len(lines) and lines[j].startswith("|"):
            j += 1
        before = [x for x in lines[:i] if x.strip()]
        caption = before[-1] if before else ""
        if caption != "Dissertation:" and not lines[i].startswith("| claim | outcome |"):
            if (caption.startswith("**") and caption.endswith("**")) or caption.endswith(":"):
                out += [caption, ""]
            out += [*lines[i:j], ""]
        i = j
    return out


def digest(report: str, link: str) -> str:
    """The digest of ``report`` (a report.md's text), its links pointing at ``link``."""
    parts = sections(report)
    head = report.splitlines()
    start = next((i for i, x in enumerate(head) if x.startswith("| experiment |")), None)
    if start is None:
        raise ValueError("the report has no summary table")
    end = next(i for i in range(start, len(head)) if not head[i].startswith("|"))
    lines = [re.sub(r"\]\(#", f"]({link}#", x) for x in head[start:end]] + [""]
    for name, body in parts.items():
        title = body[0][3:]
        result = next((x for x in body if x.startswith("Result (")), None)
        if result is None:
            raise ValueError(f"section {name!r} of the report has no result line")
        lines += [f"### [{title}]({link}#{name})", "", *_tables(body[1:]), result, ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def digest_in(doc: str, path: str) -> str:
    """The digest that ``doc`` (a docs page's text) holds between the markers for ``path``."""
    begin = next((x for x in doc.splitlines() if x.startswith(f"<!-- the digest of {path}:")), None)
    if begin is None or END not in doc.split(begin, 1)[1]:
        raise ValueError(f"no digest of {path} between its markers")
    return doc.split(begin + "\n", 1)[1].split(END, 1)[0]


def _block(report: str, name: str) -> tuple[int, int]:
    """Where the section ``name`` (its anchor to the next anchor or the closing line) lies in ``report``."""
    start = report.find(f'<a id="{name}"></a>\n')
    if start < 0:
        raise ValueError(f"the report has no section {name!r}")
    ends = [i for i in (report.find('\n<a id="', start + 1), report.find("\nThe compute time of every step", start))
            if i >= 0]
    return start, min(ends) + 1 if ends else len(report)


def _read(folder: Path) -> tuple[str, dict]:
    return ((folder / "report.md").read_text(encoding="utf-8"),
            json.loads((folder / "report.json").read_text(encoding="utf-8")))


def figures_as_text(report: str, run: str) -> str:
    """The report's figures (``![label](path)``, relative to the run's folder) as text naming the
    run's folder ``run``: a copy of the report kept in the docs links no missing file."""
    def text(m: re.Match) -> str:
        return f"*(figure {m.group(1)}: {m.group(2)} in the run's folder, {run})*"

    return re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", text, report)


def splice(base: str | Path, new: str | Path, names: list[str], run: str = "results/reduced") -> dict:
    """Replaces the experiments ``names`` of the report in folder ``base`` (report.md, report.json)
    by those of the report in folder ``new`` (an experiment the report lacks is added after the
    others), which must be every experiment of the newer report
    (so that its step times and commits are theirs): their sections (figures as text naming
    ``run``, see :func:`figures_as_text`), summary rows, verdicts, step times and, where both
    reports record them, the steps' commits and the report's line on them; report.json records
    the splice (the experiments and the commit that wrote the newer report). Both reports must be
    of one scale and one set of seeds; both files are checked before either is written."""
    base, new = Path(base), Path(new)
    md, js = _read(base)
    new_md, new_js = _read(new)
    new_md = figures_as_text(new_md, run)
    if not names:
        raise ValueError("name at least one experiment to splice")
    if set(names) != set(new_js["experiments"]):
        raise ValueError(f"splice every experiment of the newer report ({', '.join(new_js['experiments'])}), "
                         f"not {', '.join(names)}: its step times are theirs")
    if js["scale"] != new_js["scale"]:
        raise ValueError(f"the reports are of different scales: {js['scale']} and {new_js['scale']}")
    for key in ("seeds", "seeds_per_cell"):
        if js.get(key) != new_js.get(key):
            raise ValueError(f"the reports ran different seeds ({key}: {js.get(key)} and {new_js.get(key)})")
    for name in names:
        row = re.compile(rf"^\| \[[^\]]+\]\(#{re.escape(name)}\) \|.*$", re.M)
        line = row.search(new_md)
        if line is None:
            raise ValueError(f"the newer report has no summary row for {name!r}")
        c, d = _block(new_md, name)
        if name in js["experiments"]:  # replaced where it stands
            a, b = _block(md, name)
            old_line = row.search(md)
            if old_line is None:
                raise ValueError(f"the report has no summary row for {name!r}")
            md = md[:a] + new_md[c:d] + md[b:]
            md = md.replace(old_line.group(0), line.group(0), 1)
        else:  # added after the others, in the summary and as a section
            last = list(re.finditer(r"^\| \[[^\]]+\]\(#[^)]+\) \|.*$", md, flags=re.M))
            end = md.find("\nThe compute time of every step")
            if not last or end < 0:
                raise ValueError("the report has no summary table or no closing line")
            md = md[:end + 1] + new_md[c:d] + md[end + 1:]
            at = last[-1].end()
            md = md[:at] + "\n" + line.group(0) + md[at:]
            js["skipped"] = [s for s in js.get("skipped", []) if not s.startswith(f"{name}:")]
        js["experiments"][name] = new_js["experiments"][name]
    js["step_seconds"].update(new_js["step_seconds"])
    js["compute_hours"] = round(sum(js["step_seconds"].values()) / 3600, 2)
    if isinstance(js.get("step_commits"), dict) and isinstance(new_js.get("step_commits"), dict):
        redone = {n for steps in new_js["step_commits"].values() for n in steps}
        commits = {c: [n for n in steps if n not in redone] for c, steps in js["step_commits"].items()}
        for c, steps in new_js["step_commits"].items():
            commits.setdefault(c, []).extend(steps)
        js["step_commits"] = {c: steps for c, steps in commits.items() if steps}
        md = _PROVENANCE.sub(lambda _: provenance(js["step_commits"]), md, count=1)
    else:
        js.pop("step_commits", None)  # not known for every step any more
        md = _PROVENANCE.sub("The steps ran at several commits (report.json, `spliced`).", md, count=1)
    js.setdefault("spliced", []).append({"experiments": names, "report_commit": new_js.get("commit")})
    sections(md)  # still a report
    write_atomic(base / "report.md", md)
    write_atomic(base / "report.json", json.dumps(js, indent=2) + "\n")
    return js


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="a report.md written by `dmptools reproduce` (with --splice: its folder)")
    ap.add_argument("--link", help="the report's path as the docs page links it")
    ap.add_argument("--splice", metavar="NEW", help="folder of a newer report whose experiments (--only) replace these")
    ap.add_argument("--only", action="append", default=[], help="an experiment to splice (repeatable)")
    ap.add_argument("--run", default="results/reduced", help="the run's folder as the spliced figures name it")
    a = ap.parse_args()
    if a.splice:
        js = splice(a.report, a.splice, a.only, a.run)
        print(f"spliced {', '.join(a.only)} into {a.report}: {js['compute_hours']} core-hours in the steps")
        return
    if not a.link:
        ap.error("--link is needed for a digest")
    with open(a.report, encoding="utf-8") as f:
        text = f.read()
    print(BEGIN.format(path=a.report, link=a.link))
    print(digest(text, a.link) + END)


if __name__ == "__main__":
    main()

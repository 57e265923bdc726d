"""The digest of a reproduction report that docs/results.md shows: the report's summary table,
then per experiment its own tables (not the dissertation's, not the checks) and its result line,
each linked to the report. Written between two markers, so that a test can check that the docs
hold the digest of the committed report, and that the report's verdicts are its report.json's:

    python -m dmptools.experiments.digest docs/reduced/report.md --link reduced/report.md
"""

from __future__ import annotations

import argparse
import re

__all__ = ["BEGIN", "END", "digest", "digest_in", "sections", "summary_results"]

BEGIN = "<!-- the digest of {path}: python -m dmptools.experiments.digest {path} --link {link} -->"
END = "<!-- end of the digest -->"
_ANCHOR = re.compile(r'^<a id="([^"]+)"></a>$')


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
    (the publication's own) or whose header is a check's ("| claim | outcome |") is left out; a
    bold caption just before a table is kept with it."""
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
            if caption.startswith("**") and caption.endswith("**"):
                out += [caption, ""]
            out += [*lines[i:j], ""]
        i = j
    return out


def digest(report: str, link: str) -> str:
    """The digest of ``report`` (a report.md's text), its links pointing at ``link``."""
    parts = sections(report)
    head = report.splitlines()
    start = next(i for i, x in enumerate(head) if x.startswith("| experiment |"))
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
    if begin is None or END not in doc:
        raise ValueError(f"no digest of {path} between its markers")
    return doc.split(begin + "\n", 1)[1].split(END, 1)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="a report.md written by `dmptools reproduce`")
    ap.add_argument("--link", required=True, help="the report's path as the docs page links it")
    a = ap.parse_args()
    with open(a.report, encoding="utf-8") as f:
        text = f.read()
    print(BEGIN.format(path=a.report, link=a.link))
    print(digest(text, a.link) + END)


if __name__ == "__main__":
    main()

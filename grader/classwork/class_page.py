"""The class page of `grade-all`: `class.html`, one self-contained page an instructor works
from, over every student's results.json. It opens with the roster: one row per student (the
roster's students when one is given, those who handed nothing in among them) with the verdict,
the status, each test, the hints, the time and the similarity flag, sortable by any column and
filtered by a search box (a small inline script; nothing is fetched), each name linking to the
student's report.html and viewers. Below it the class's numbers: the grade distribution, pass
rates per test, the hints students hit, where in the bags maps first part, the slowest
submissions, the similarity pairs when computed.

Built from the results.json files alone, so a resumed grading reports the whole class. The charts
are matplotlib's, inlined as SVG with selectable text, each beside the table of its numbers.
Every text that came from a submission is escaped; the page never runs or links anything of a
submission's but the grader's own reports.
"""

from __future__ import annotations

import html
import io
import json
import math
import re
import textwrap
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from grader.classwork.similarity import Similarity, pairs_table
from occugrid.extras import require_extra

if TYPE_CHECKING:
    from grader.classwork.roster import Match

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; max-width: 1600px; color: #222; }
.plot { display: flex; gap: 2em; align-items: flex-start; flex-wrap: wrap; margin: 1em 0; }
table { border-collapse: collapse; } td, th { padding: 0.3em 0.8em; border-bottom: 1px solid #ddd;
  text-align: left; vertical-align: top; }
td.n { text-align: right; }
#roster th { cursor: pointer; user-select: none; position: sticky; top: 0; background: #fff; }
#roster th[data-order=asc]::after { content: " \\25B2"; }
#roster th[data-order=desc]::after { content: " \\25BC"; }
#roster td.passed { color: #1a7f37; } #roster td.failed { color: #c62828; }
#roster tr.missing td, #roster tr.not_gradable td { background: #fff8e1; }
#roster th.test { font-size: 0.8em; font-weight: normal; max-width: 9em; }
#filter { font-size: 1em; padding: 0.3em; width: 24em; margin: 0.5em 0; }
"""
# Sorts the roster by the column whose header is clicked (again: the other way), numbers by
# their data-sort value, and hides the rows that do not contain the filter box's text.
_ROSTER_SCRIPT = """<script>
(() => {
  const table = document.getElementById("roster");
  const body = table.tBodies[0];
  const heads = Array.from(table.tHead.rows[0].cells);
  const value = (row, col, num) => {
    const cell = row.cells[col];
    const text = cell.dataset.sort ?? cell.textContent.trim();
    if (!num) return text.toLowerCase();
    return text === "" ? -Infinity : Number(text);
  };
  heads.forEach((th, col) => th.addEventListener("click", () => {
    const up = th.dataset.order !== "asc";
    heads.forEach((h) => delete h.dataset.order);
    th.dataset.order = up ? "asc" : "desc";
    const num = th.dataset.type === "num";
    const rows = Array.from(body.rows).sort((a, b) => {
      const x = value(a, col, num), y = value(b, col, num);
      return (x < y ? -1 : x > y ? 1 : 0) * (up ? 1 : -1);
    });
    body.append(...rows);
  }));
  const filter = document.getElementById("filter");
  const shown = document.getElementById("shown");
  filter.addEventListener("input", () => {
    const words = filter.value.trim().toLowerCase();
    let count = 0;
    for (const row of body.rows) {
      row.hidden = words !== "" && !row.textContent.toLowerCase().includes(words);
      count += !row.hidden;
    }
    shown.textContent = count + " of " + body.rows.length + " students shown";
  });
})();
</script>"""
SLOWEST = 5
HISTOGRAM_BINS = 10
_BAR = "#4285f4"
LABEL_WIDTH = 48  # characters a chart's label is wrapped at (never cut)
HEADER_CHARS = 40  # a roster column's header beyond this is cut; hovering shows it whole
# kth verdicts sorted best last, so a click on the column puts the F first
GRADE_ORDER = {"F": 0, "E": 1, "C": 2}


def require_class_extras(*, similarity: bool) -> None:
    """Raise, in one line, when the page's charts (or the similarity asked for) cannot be made."""
    require_extra("matplotlib", "grade-all's class page (its charts)")
    if similarity:
        require_extra("copydetect", "--similarity (code similarity)")


def bar_chart(labels: list[str], values: list[float], top: float | None = None) -> str:
    """A horizontal bar chart drawn by matplotlib, as inline SVG: one labelled bar per value
    (labels wrapped, never cut), scaled to `top` (default the largest value), the value written
    after the bar (as a percentage when `top` is 1)."""
    require_extra("matplotlib", "grade-all's class page (its charts)")
    import matplotlib as mpl  # noqa: PLC0415  # the instructor extra: only when a page is drawn
    from matplotlib.figure import Figure  # noqa: PLC0415

    wrapped = [textwrap.fill(label, LABEL_WIDTH) for label in labels]
    lines = sum(w.count("\n") + 1 for w in wrapped)
    figure = Figure(figsize=(8.5, 0.6 + 0.3 * max(lines, 2)))
    axes = figure.subplots()
    rows = range(len(values))
    bars = axes.barh(rows, values, color=_BAR)
    axes.set_yticks(rows, wrapped, fontsize=10)
    axes.invert_yaxis()
    scale = top if top else max(values, default=0) or 1
    axes.set_xlim(0, scale * 1.15)
    shown = [f"{v:.0%}" if top == 1 else f"{v:g}" for v in values]
    axes.bar_label(bars, labels=shown, padding=3, fontsize=10)
    axes.spines[["top", "right"]].set_visible(False)
    if top == 1:
        axes.xaxis.set_major_formatter(mpl.ticker.PercentFormatter(1.0))
    else:  # counts of students: whole ticks
        axes.xaxis.set_major_locator(mpl.ticker.MaxNLocator(integer=True))
    buffer = io.StringIO()
    # text stays text (selectable, crisp); a fixed salt and no date: the same class, the same page
    with mpl.rc_context({"svg.fonttype": "none", "svg.hashsalt": "occugrid"}):
        figure.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    svg = buffer.getvalue()
    return svg[svg.index("<svg") :]


def _plot(
    title: str, labels: list[str], values: list[float], table: str, top: float | None = None
) -> str:
    svg = bar_chart(labels, values, top)
    return (
        f"<h3>{html.escape(title)}</h3><div class='plot'>"
        f"<figure role='img' aria-label='{html.escape(title)}'>{svg}</figure>{table}</div>"
    )


def _table(head: list[str], rows: list[list[Any]]) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = [f"<table><tr>{cells}</tr>"]
    for row in rows:
        tds = "".join(
            f"<td class='n'>{v}</td>"
            if isinstance(v, int | float)
            else f"<td>{html.escape(v)}</td>"
            for v in row
        )
        body.append(f"<tr>{tds}</tr>")
    body.append("</table>")
    return "".join(body)


def load_results(out: Path, everyone: list[str]) -> dict[str, dict[str, Any]]:
    """Each graded student's results.json (students not graded yet are left out)."""
    found = {}
    for student in everyone:
        path = out / student / "results.json"
        if path.exists():
            found[student] = json.loads(path.read_text())
    return found


def verdict(lab: str, results: dict[str, Any]) -> str:
    """A student's verdict as the class report groups it."""
    extra = results.get("extra_data", {})
    if lab == "kth":
        return str(extra.get("grade", "F"))
    checkpoints = extra.get("checkpoints", {})
    passed = [k for k in ("1", "2") if checkpoints.get(k)]
    if len(passed) == 2:
        return "both checkpoints"
    return f"checkpoint {passed[0]} only" if passed else "neither checkpoint"


def grade_distribution(lab: str, results: dict[str, dict[str, Any]]) -> list[tuple[str, int]]:
    """(verdict, students) for every verdict of the lab, best first, none left out."""
    counts = Counter(verdict(lab, r) for r in results.values())
    order = (
        ["C", "E", "F"]
        if lab == "kth"
        else ["both checkpoints", "checkpoint 1 only", "checkpoint 2 only", "neither checkpoint"]
    )
    return [(v, counts.get(v, 0)) for v in order]


def pass_rates(results: dict[str, dict[str, Any]]) -> list[tuple[str, int, int]]:
    """(test name, students who passed it, students who had it), in the tests' order."""
    passed: Counter[str] = Counter()
    had: Counter[str] = Counter()
    for r in results.values():
        for test in r.get("tests", []):
            had[test["name"]] += 1
            passed[test["name"]] += test["status"] == "passed"
    return [(name, passed[name], n) for name, n in had.items()]


def hint_counts(results: dict[str, dict[str, Any]]) -> list[tuple[str, int]]:
    """How many students got each hint (a student once however often it was given), most
    first."""
    counts = Counter(
        h for r in results.values() for h in set(r.get("extra_data", {}).get("hints", []))
    )
    return counts.most_common()


def first_wrong_scans(results: dict[str, dict[str, Any]]) -> dict[str, list[int]]:
    """Per bag, the scan after which each student's map first differs (students whose maps
    agree, or who gave no map, are not in it)."""
    scans: dict[str, list[int]] = {}
    for r in results.values():
        for bag, scan in r.get("extra_data", {}).get("first_wrong_scan", {}).items():
            scans.setdefault(bag, [])
            if scan is not None:
                scans[bag].append(int(scan))
    return scans


def histogram(values: list[int], bins: int = HISTOGRAM_BINS) -> list[tuple[str, int]]:
    """(scan range, count) over `bins` equal ranges from scan 0 to the largest value."""
    width = max(1, math.ceil((max(values) + 1) / bins))
    counts = Counter(v // width for v in values)
    top = max(values) // width
    return [
        (f"{k * width}" if width == 1 else f"{k * width}-{k * width + width - 1}", counts.get(k, 0))
        for k in range(top + 1)
    ]


def slowest(results: dict[str, dict[str, Any]], n: int = SLOWEST) -> list[tuple[str, float]]:
    times = [
        (s, float(r.get("extra_data", {}).get("callback_seconds", 0.0))) for s, r in results.items()
    ]
    return sorted(times, key=lambda t: (-t[1], t[0]))[:n]


@dataclass(frozen=True)
class RosterRow:
    """One student's row of the roster: `results` is None when there are none (yet)."""

    student: str
    status: str  # graded, not_gradable, missing (nothing handed in), not graded (no results)
    results: dict[str, Any] | None = None
    name: str = ""  # the roster's name for the student, when it has one
    report: str | None = None  # the report's address relative to class.html
    viewers: list[tuple[str, str]] = field(default_factory=list)  # (run, address)


_SAFE_VIEWER = re.compile(r"\Aviewers/[\w.\-]+\.html\Z")


def _opening_scan(viewer: dict[str, Any]) -> str:
    """The fragment that opens a viewer where the student's map parts from the reference's, as
    the student's report.html links it (nothing when the maps never part)."""
    first = viewer.get("first_divergence")
    return f"#scan={first}" if isinstance(first, int) and not isinstance(first, bool) else ""


def _roster_name(cells: dict[str, str]) -> str:
    if cells.get("Student"):  # Canvas: "Last, First"
        return cells["Student"]
    return " ".join(cells.get(c, "") for c in ("First name", "Last name", "Surname")).strip()


def roster_rows(
    out: Path,
    everyone: list[str],
    results: dict[str, dict[str, Any]],
    matched: Match | None = None,
) -> list[RosterRow]:
    """The roster's rows: the roster's students in its order, then the submissions it lacks;
    without a roster, every submission. Links only to the grader's files that exist."""
    names = [*matched.roster.rows, *matched.unlisted] if matched is not None else list(everyone)
    rows = []
    for student in names:
        cells = matched.roster.rows.get(student, {}) if matched is not None else {}
        name = _roster_name(cells)
        found = results.get(student)
        if found is None:
            status = "not graded" if student in everyone else "missing"
            rows.append(RosterRow(student, status, name=name))
            continue
        extra = found.get("extra_data", {})
        folder = quote(student)
        report = next(
            (
                f"{folder}/{f}"
                for f in ("report.html", "results.json")
                if (out / student / f).exists()
            ),
            None,
        )
        viewers = [
            (str(v.get("run", "")), f"{folder}/{quote(v['path'])}{_opening_scan(v)}")
            for v in extra.get("viewers", [])
            if isinstance(v, dict)
            and _SAFE_VIEWER.match(str(v.get("path", "")))
            and (out / student / v["path"]).is_file()
        ]
        status = str(extra.get("status", "graded"))
        rows.append(RosterRow(student, status, found, name, report, viewers))
    return rows


def _cell(text: str, sort: str | float | None = None, css: str = "", title: str = "") -> str:
    """A roster cell; `text` is HTML already, the attributes are escaped here (a folder's name
    is the student's, and may hold any character)."""
    attrs = f" data-sort='{html.escape(str(sort))}'" if sort is not None else ""
    attrs += f" class='{html.escape(css)}'" if css else ""
    attrs += f" title='{html.escape(title)}'" if title else ""
    return f"<td{attrs}>{text}</td>"


def _short(test: str) -> str:
    """A test's column header: its name, "Checkpoint N" as "CP N", with the middle left out
    beyond HEADER_CHARS, since tests of one kind differ at their ends (`... returns False
    without ~x/num`); the whole name is the header's tooltip and in the pass-rate table."""
    short = re.sub(r"\ACheckpoint (\d)", r"CP \1", test)
    if len(short) <= HEADER_CHARS:
        return short
    head = HEADER_CHARS // 2 - 2
    return short[:head] + "…" + short[-(HEADER_CHARS - head - 1) :]


def roster_table(lab: str, rows: list[RosterRow], similarity: Similarity | None = None) -> str:
    """The roster as a table the page's script sorts and filters."""
    tests = list(dict.fromkeys(t["name"] for r in rows if r.results for t in r.results["tests"]))
    named = any(r.name for r in rows)
    head = [("student", "text")] + ([("name", "text")] if named else [])
    verdicts = ["grade"] if lab == "kth" else ["checkpoint 1", "checkpoint 2"]
    head += [(v, "num") for v in verdicts] + [("score", "num"), ("status", "text")]
    head += [(t, "num") for t in tests] + [("hints", "num"), ("seconds", "num")]
    partners: dict[str, list[tuple[str, float]]] = {}
    if similarity is not None:
        head.append(("similar to", "num"))
        for pair in similarity.flagged:
            partners.setdefault(pair.a.name, []).append((pair.b.name, pair.score))
            partners.setdefault(pair.b.name, []).append((pair.a.name, pair.score))
    ths = "".join(
        f"<th data-type='{kind}' class='test' title='{html.escape(h)}'>"
        f"{html.escape(_short(h))}</th>"
        if h in tests
        else f"<th data-type='{kind}'>{html.escape(h)}</th>"
        for h, kind in head
    )
    body = [
        "<input id='filter' type='search' placeholder='Filter: a name, a status, a grade' "
        "aria-label='filter the roster'>",
        f"<span id='shown'>{len(rows)} of {len(rows)} students shown</span>",
        f"<table id='roster'><thead><tr>{ths}</tr></thead><tbody>",
    ]
    for row in rows:
        name = html.escape(row.student)
        link = f"<a href='{row.report}'>{name}</a>" if row.report else name
        links = " ".join(f"<a href='{href}'>{html.escape(run)}</a>" for run, href in row.viewers)
        cells = [_cell(f"{link} <small>{links}</small>" if links else link, row.student)]
        if named:
            cells.append(_cell(html.escape(row.name)))
        extra = row.results.get("extra_data", {}) if row.results else {}
        graded = row.results is not None and row.status == "graded"
        if lab == "kth":
            grade = str(extra.get("grade", "F")) if graded else ""
            cells.append(_cell(grade, GRADE_ORDER.get(grade, "")))
        else:
            for k in ("1", "2"):
                mark = extra.get("checkpoints", {}).get(k) if graded else None
                text = "" if mark is None else "yes" if mark else "no"
                cells.append(_cell(text, "" if mark is None else int(bool(mark))))
        score = row.results.get("score") if graded and row.results else None
        cells.append(_cell("" if score is None else f"{score:g}", "" if score is None else score))
        reason = str(extra.get("status_reason", ""))
        cells.append(_cell(html.escape(row.status), title=reason))
        by_name = {t["name"]: t for t in row.results["tests"]} if row.results else {}
        for test in tests:
            status = by_name[test]["status"] if test in by_name else ""
            mark = {"passed": "✓", "failed": "✗"}.get(status, "")
            cells.append(_cell(mark, {"passed": 1, "failed": 0}.get(status, ""), status, test))
        hints = list(extra.get("hints", []))
        cells.append(
            _cell(str(len(hints)) if row.results else "", len(hints), "", "\n".join(hints))
        )
        seconds = extra.get("callback_seconds")
        cells.append(
            _cell("" if seconds is None else f"{seconds:g}", seconds if seconds is not None else "")
        )
        if similarity is not None:
            mine = sorted(partners.get(row.student, []), key=lambda p: -p[1])
            text = ", ".join(f"{html.escape(other)} ({score:.2f})" for other, score in mine)
            cells.append(_cell(text, mine[0][1] if mine else 0))
        css = html.escape(row.status.replace(" ", "_"))
        body.append(f"<tr class='{css}'>{''.join(cells)}</tr>")
    body.append("</tbody></table>")
    body.append(_ROSTER_SCRIPT)
    return "\n".join(body)


def class_report_html(
    lab: str,
    results: dict[str, dict[str, Any]],
    similarity: Similarity | None = None,
    rows: list[RosterRow] | None = None,
) -> str:
    """The class page; `rows` the roster (default: one row per student of `results`)."""
    title = "DD2410 Mapping" if lab == "kth" else "Berkeley lab 6"
    if rows is None:
        rows = [
            RosterRow(s, str(r.get("extra_data", {}).get("status", "graded")), r)
            for s, r in results.items()
        ]
    counts = Counter(r.status for r in rows)
    others = ", ".join(
        f"{n} {status}" for status, n in sorted(counts.items()) if status != "graded"
    )
    body = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{title}: the class</title><style>{_STYLE}</style></head><body>",
        f"<h1>{title}: the class</h1>",
        f"<p>{len(results)} students graded.</p>",
        f"<h2>Roster</h2><p>{len(rows)} students" + (f" ({others})" if others else "") + ".</p>",
        roster_table(lab, rows, similarity),
        "<h2>Grades</h2>",
    ]
    dist = grade_distribution(lab, results)
    body.append(
        _plot(
            "Grade distribution",
            [v for v, _ in dist],
            [c for _, c in dist],
            _table(["verdict", "students"], [list(d) for d in dist]),
        )
    )
    rates = pass_rates(results)
    if rates:
        heading = "per bag and criterion" if lab == "kth" else "per checkpoint test"
        body.append(
            _plot(
                f"Pass rates {heading}",
                [name for name, _, _ in rates],
                [p / n for _, p, n in rates],
                _table(["test", "passed", "of"], [[name, p, n] for name, p, n in rates]),
                top=1,
            )
        )
    body.append("<h2>Hints</h2>")
    hints = hint_counts(results)
    body.append(
        _table(["hint", "students"], [[h, c] for h, c in hints])
        if hints
        else "<p>No hints given.</p>"
    )
    body.append("<h2>Where in the bags the maps first part</h2>")
    scans = first_wrong_scans(results)
    if not scans:
        body.append(
            "<p>The Berkeley grader compares each bag's final map, not scan by scan.</p>"
            if lab == "berkeley"
            else "<p>No bag was compared.</p>"
        )
    for bag, values in scans.items():
        if not values:
            body.append(
                f"<h3>{html.escape(bag)}</h3><p>No map that was compared differs from the "
                "correct one on this bag.</p>"
            )
            continue
        bins = histogram(values)
        body.append(
            _plot(
                f"{bag}: the first wrong scan ({len(values)} students)",
                [b for b, _ in bins],
                [c for _, c in bins],
                _table(["scans", "students"], [list(b) for b in bins]),
            )
        )
    body.append("<h2>The slowest submissions</h2>")
    body.append(
        _table(["student", "seconds in its callbacks"], [[s, t] for s, t in slowest(results)])
    )
    if similarity is not None:
        body.append("<h2>Code similarity</h2>")
        body.append(pairs_table(similarity, "similarity.html"))
    body.append("</body></html>")
    return "\n".join(body)


def write_class_report(
    lab: str,
    out: Path,
    everyone: list[str],
    similarity: Similarity | None = None,
    matched: Match | None = None,
) -> Path:
    """DIR/class.html from every graded student's results.json (and the roster, when given)."""
    page = out / "class.html"
    results = load_results(out, everyone)
    rows = roster_rows(out, everyone, results, matched)
    page.write_text(class_report_html(lab, results, similarity, rows), encoding="utf-8")
    return page


def write_class_files(
    lab: str,
    out: Path,
    everyone: dict[str, Path],
    *,
    similarity: bool,
    roster: Match | None = None,
) -> list[str]:
    """DIR/class.html over every graded student, after DIR/similarity.csv and .html when
    `similarity`; returns a line per file written, for the command to print."""
    from grader.classwork.similarity import (  # noqa: PLC0415  # copydetect only when asked
        DEFAULT_THRESHOLD,
        find_similar,
        sources,
        write_reports,
    )

    written = []
    pairs = None
    if similarity:
        # a student whose file cannot be found has their grade already; here they are left out
        found, skipped = sources(lab, everyone, earlier=False, strict=False)
        pairs = find_similar(lab, found, [], DEFAULT_THRESHOLD, skipped)
        csv_path, _ = write_reports(pairs, out)
        flagged = len(pairs.flagged)
        written.append(f"wrote {csv_path} ({flagged} pairs at or over {DEFAULT_THRESHOLD})")
    written.append(f"wrote {write_class_report(lab, out, list(everyone), pairs, roster)}")
    return written

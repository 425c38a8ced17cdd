"""The class report of `grade-all`: `class.html`, one self-contained page over every student's
results.json (the grade distribution, pass rates per bag and per test, the hints students hit,
where in the bags maps first part, the slowest submissions, the similarity pairs when computed).

Built from the results.json files alone, so a resumed grading reports the whole class. Plots are
bar charts drawn with Pillow (already a dependency; matplotlib is not one at run time, and a bar
chart needs nothing it has), embedded as PNG, each beside the table of its numbers. Every text
that came from a submission is escaped.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

from PIL import Image, ImageDraw, ImageFont

from grader.classwork.similarity import Similarity, pairs_table

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; max-width: 1400px; color: #222; }
.plot { display: flex; gap: 2em; align-items: flex-start; flex-wrap: wrap; margin: 1em 0; }
table { border-collapse: collapse; } td, th { padding: 0.3em 0.8em; border-bottom: 1px solid #ddd;
  text-align: left; vertical-align: top; }
td.n { text-align: right; }
"""
# Sets <body data-images="loaded/total"> once the page has loaded: a browser test reads it.
_IMAGES_CHECK = """<script>
window.addEventListener("load", () => {
  const images = Array.from(document.images);
  const loaded = images.filter((i) => i.complete && i.naturalWidth > 0).length;
  document.body.dataset.images = loaded + "/" + images.length;
});
</script>"""
SLOWEST = 5
HISTOGRAM_BINS = 10
_BAR = (66, 133, 244)


def bar_chart(labels: list[str], values: list[float], top: float | None = None) -> bytes:
    """A horizontal bar chart as PNG: one labelled bar per value, scaled to `top` (default the
    largest value), the value written after the bar."""
    font = ImageFont.load_default(size=13)
    label_width, bar_width, row = 300, 300, 22
    image = Image.new("RGB", (label_width + bar_width + 60, row * len(labels) + 10), "white")
    draw = ImageDraw.Draw(image)
    scale = top if top else max(values, default=0) or 1
    for k, (label, value) in enumerate(zip(labels, values, strict=True)):
        y = 5 + k * row
        short = label if len(label) <= 40 else label[:39] + "…"
        draw.text((4, y + 3), short, fill="black", font=font)
        length = round(bar_width * value / scale)
        draw.rectangle((label_width, y + 2, label_width + length, y + row - 4), fill=_BAR)
        shown = f"{value:.0%}" if top == 1 else f"{value:g}"
        draw.text((label_width + length + 4, y + 3), shown, fill="black", font=font)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def _plot(
    title: str, labels: list[str], values: list[float], table: str, top: float | None = None
) -> str:
    data = base64.b64encode(bar_chart(labels, values, top)).decode()
    return (
        f"<h3>{html.escape(title)}</h3><div class='plot'>"
        f"<img alt='{html.escape(title)}' src='data:image/png;base64,{data}'>{table}</div>"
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


def class_report_html(
    lab: str, results: dict[str, dict[str, Any]], similarity: Similarity | None = None
) -> str:
    title = "DD2410 Mapping" if lab == "kth" else "Berkeley lab 6"
    body = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{title}: the class</title><style>{_STYLE}</style></head><body>",
        f"<h1>{title}: the class</h1>",
        f"<p>{len(results)} students graded.</p>",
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
    body.append(_IMAGES_CHECK)
    body.append("</body></html>")
    return "\n".join(body)


def write_class_report(
    lab: str, out: Path, everyone: list[str], similarity: Similarity | None = None
) -> Path:
    """DIR/class.html from every graded student's results.json."""
    page = out / "class.html"
    page.write_text(
        class_report_html(lab, load_results(out, everyone), similarity), encoding="utf-8"
    )
    return page


def write_class_files(
    lab: str, out: Path, everyone: dict[str, Path], *, similarity: bool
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
    written.append(f"wrote {write_class_report(lab, out, list(everyone), pairs)}")
    return written

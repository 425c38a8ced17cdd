"""The human report of a graded submission: one self-contained HTML page, images embedded.

Every text that came from the submission's process (error messages, tracebacks) is escaped: the
report shows it, never interprets it.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np

from grader.kth import BagGrade, KthGrade
from grader.kth_compare import Criterion, occupied_mask
from grader.results import kth_tests
from occugrid.grid import KTH_CELLS
from occugrid.render import DIFF_EXTRA, DIFF_MISSING, DIFF_OTHER, kth_diff_rgb, kth_rgb, png_bytes

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; max-width: 1400px; color: #222; }
h1 { margin-bottom: 0.2em; } .grade { font-size: 2.5em; font-weight: bold; }
.pass { color: #1a7f37; } .fail { color: #c62828; }
figure { display: inline-block; margin: 0.5em 1em 0.5em 0; text-align: center; }
figure img { image-rendering: pixelated; border: 1px solid #ccc; width: 450px; }
pre { background: #f6f8fa; padding: 0.8em; overflow-x: auto; white-space: pre-wrap; }
table { border-collapse: collapse; } td, th { padding: 0.3em 0.8em; border-bottom: 1px solid #ddd;
  text-align: left; vertical-align: top; }
.swatch { display: inline-block; width: 1em; height: 1em; vertical-align: middle; }
.hint { background: #fff8e1; border-left: 4px solid #f9a825; padding: 0.5em 1em; margin: 0.5em 0; }
"""


def _img(rgb: np.ndarray, caption: str) -> str:
    data = base64.b64encode(png_bytes(rgb, scale=2)).decode()
    return (
        f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _swatch(colour: tuple[int, int, int], label: str) -> str:
    r, g, b = colour
    return f'<span class="swatch" style="background: rgb({r},{g},{b})"></span> {label}'


def _occupied_grid(mask: np.ndarray) -> np.ndarray:
    return np.where(mask, KTH_CELLS.occupied, KTH_CELLS.unknown).astype(np.int8)


def _criterion_row(name: str, criterion: Criterion, stamps: np.ndarray | None) -> str:
    state = (
        '<span class="pass">passed</span>'
        if criterion.passed
        else ('<span class="fail">failed</span>')
    )
    detail = html.escape(criterion.detail)
    if not criterion.passed and criterion.first_scan is not None:
        when = ""
        if stamps is not None and criterion.first_scan < len(stamps):
            when = f" (stamp {stamps[criterion.first_scan] / 1e9:.3f} s)"
        detail += f"<br>first differs after scan {criterion.first_scan}{when}"
    return f"<tr><td>{html.escape(name)}</td><td>{state}</td><td>{detail}</td></tr>"


def _bag_section(bag: BagGrade) -> str:
    title = html.escape(bag.bag) + (" (hidden bag)" if bag.hidden else "")
    parts = [f"<h2>{title}</h2>"]
    if bag.comparison is None or bag.mine is None or bag.right is None:
        parts.append("<p class='fail'>No result for this bag: the run gave nothing to compare.</p>")
        parts.append(f"<pre>{html.escape(bag.problem)}</pre>")
        return "\n".join(parts)
    c, mine, right = bag.comparison, bag.mine, bag.right
    rows = [
        _criterion_row("occupied cells (E)", c.occupied, mine.stamps),
        _criterion_row("map with free space (C)", c.c_map, mine.stamps),
        _criterion_row("map updates (C)", c.updates, mine.stamps),
        _criterion_row("inflated map (C)", c.inflated, mine.stamps),
    ]
    parts.append("<table><tr><th>criterion</th><th></th><th>detail</th></tr>")
    parts.extend(rows)
    parts.append("</table>")
    parts.extend(f"<div class='hint'>{html.escape(h)}</div>" for h in bag.hints)
    mine_occ, right_occ = _occupied_grid(occupied_mask(mine)), _occupied_grid(occupied_mask(right))
    parts.append("<h3>Occupied cells (every cell some scan set occupied)</h3>")
    parts.append(_img(kth_rgb(mine_occ), "yours"))
    parts.append(_img(kth_rgb(right_occ), "correct"))
    parts.append(_img(kth_diff_rgb(mine_occ, right_occ), "difference"))
    parts.append("<h3>Final map</h3>")
    parts.append(_img(kth_rgb(mine.final), "yours"))
    parts.append(_img(kth_rgb(right.final), "correct"))
    parts.append(_img(kth_diff_rgb(mine.final, right.final), "difference"))
    parts.append("<h3>Inflated map</h3>")
    parts.append(_img(kth_rgb(mine.inflated), "yours"))
    parts.append(_img(kth_rgb(right.inflated), "correct"))
    parts.append(_img(kth_diff_rgb(mine.inflated, right.inflated), "difference"))
    return "\n".join(parts)


def kth_report_html(grade: KthGrade) -> str:
    verdict = "pass" if grade.grade != "F" else "fail"
    legend = " &nbsp; ".join(
        [
            _swatch(DIFF_MISSING, "occupied in the correct map, not in yours"),
            _swatch(DIFF_EXTRA, "occupied in yours, not in the correct map"),
            _swatch(DIFF_OTHER, "other difference (free, unknown, c-space)"),
        ]
    )
    total = sum(t["score"] for b in grade.bags for t in kth_tests(b))
    out_of = sum(t["max_score"] for b in grade.bags for t in kth_tests(b))
    body = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>DD2410 Mapping: {html.escape(grade.submission.name)}</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>DD2410 Mapping</h1>",
        f"<p>{html.escape(str(grade.submission))}</p>",
        f"<p class='grade {verdict}'>Grade {grade.grade}</p>",
        f"<p>{total:g} of {out_of:g} tests passed; tolerance {grade.tolerance} pixels. "
        "E: the occupied cells are right on every bag. C: the map with free space, every "
        "update and the inflated map are right as well.</p>",
        f"<p>Difference images: {legend}. Images have +y up, one cell per 2x2 pixels.</p>",
        f"<p><small>Sandbox: {html.escape(grade.isolation_note)}</small></p>",
    ]
    body.extend(_bag_section(bag) for bag in grade.bags)
    body.append("</body></html>")
    return "\n".join(body)


def write_kth_report(grade: KthGrade, path: Path) -> Path:
    path.write_text(kth_report_html(grade), encoding="utf-8")
    return path

"""The human report of a graded submission: one self-contained HTML page, images embedded.

Every text that came from the submission's process (error messages, tracebacks) is escaped: the
report shows it, never interprets it.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import numpy as np

from grader.berkeley.grade import (
    EXACT,
    BagResult,
    BerkeleyGrade,
    ParameterResult,
    Result,
    ScenarioResult,
    logit,
)
from grader.kth.compare import UPDATE_RULES, Criterion, occupied_mask
from grader.kth.grade import CRITERIA, BagGrade, KthGrade, rule_contrast
from grader.results import kth_tests
from grader.roles import ADVICE, GATING, Role, Roles
from occugrid.grid import KTH_CELLS
from occugrid.numpy_compat import describe
from occugrid.render import (
    DIFF_EXTRA,
    DIFF_MISSING,
    DIFF_OTHER,
    berkeley_map_figure,
    berkeley_map_rgb,
    kth_diff_rgb,
    kth_rgb,
    png_bytes,
)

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


def _role_cell(role: Role) -> str:
    """A test's role as the report's tables show it."""
    worth = f" ({role.points:g} point{'s' if role.points != 1 else ''})" if role.gating else ""
    return f"<td class='role'>{html.escape(role.role)}{worth}</td>"


def _criterion_row(name: str, criterion: Criterion, stamps: np.ndarray | None, role: Role) -> str:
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
    return (
        f"<tr><td>{html.escape(name)}</td><td>{state}</td>{_role_cell(role)}<td>{detail}</td></tr>"
    )


def viewer_link(entry: dict[str, Any] | None, missing: str | None = None) -> str:
    """The report's line linking a run's replay viewer, opening at the first divergence (or
    saying why the run has none)."""
    if entry is None:
        if missing is None:
            return ""
        return f"<p class='viewer'>No replay viewer for this run: {html.escape(missing)}</p>"
    first = entry.get("first_divergence")
    target = html.escape(str(entry["path"]), quote=True) + (
        f"#scan={int(first)}" if first is not None else ""
    )
    where = (
        f"it opens at scan {int(first)}, where your map first differs"
        if first is not None
        else "your map never differs from the reference's"
    )
    return (
        f"<p class='viewer'><a href='{target}'>Replay this run scan by scan</a> ({where}; "
        "the page works offline, straight from the folder)</p>"
    )


def _bag_section(
    bag: BagGrade, roles: Roles, viewer: dict[str, Any] | None = None, missing: str | None = None
) -> str:
    title = html.escape(bag.bag) + (" (hidden bag)" if bag.hidden else "")
    parts = [f"<h2>{title}</h2>"]
    if bag.comparison is None or bag.mine is None or bag.right is None:
        parts.append("<p class='fail'>No result for this bag: the run gave nothing to compare.</p>")
        parts.append(f"<pre>{html.escape(bag.problem)}</pre>")
        parts.append(viewer_link(viewer, missing))
        return "\n".join(parts)
    c, mine, right = bag.comparison, bag.mine, bag.right
    names = ("occupied cells (E)", "map with free space (C)", "map updates (C)", "inflated map (C)")
    rows = [
        _criterion_row(name, getattr(c, key), mine.stamps, roles.of("kth", f"{key}/{bag.bag}"))
        for name, key in zip(names, CRITERIA, strict=True)
    ]
    parts.append("<table><tr><th>criterion</th><th></th><th>role</th><th>detail</th></tr>")
    parts.extend(rows)
    parts.append("</table>")
    notes = [*bag.hints, *filter(None, [rule_contrast(c)])]
    parts.extend(f"<div class='hint'>{html.escape(h)}</div>" for h in notes)
    mine_occ, right_occ = _occupied_grid(occupied_mask(mine)), _occupied_grid(occupied_mask(right))
    parts.append(viewer_link(viewer, missing))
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


def kth_report_html(
    grade: KthGrade,
    viewers: list[dict[str, Any]] | None = None,
    no_viewer: dict[str, str] | None = None,
) -> str:
    """The report; `viewers` (results.json's extra_data.viewers) and `no_viewer` (per run
    without a viewer, why) add each bag's replay link."""
    pages = {entry["run"]: entry for entry in viewers or []}
    reasons = no_viewer or {}
    verdict = "pass" if grade.grade != "F" else "fail"
    legend = " &nbsp; ".join(
        [
            _swatch(DIFF_MISSING, "occupied in the correct map, not in yours"),
            _swatch(DIFF_EXTRA, "occupied in yours, not in the correct map"),
            _swatch(DIFF_OTHER, "other difference (free, unknown, c-space)"),
        ]
    )
    total = sum(t["score"] for b in grade.bags for t in kth_tests(b, grade.roles))
    out_of = sum(t["max_score"] for b in grade.bags for t in kth_tests(b, grade.roles))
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
        f"<p>Updates checked by the {grade.update_rule} rule: "
        f"{html.escape(UPDATE_RULES[grade.update_rule])}.</p>",
        f"<p>Difference images: {legend}. Images have +y up, one cell per 2x2 pixels.</p>",
        f"<p><small>Sandbox: {html.escape(grade.isolation_note)}</small></p>",
    ]
    if grade.numpy_names:
        body.append(f"<div class='hint'>{html.escape(describe(grade.numpy_names))}</div>")
    body.extend(
        _bag_section(bag, grade.roles, pages.get(bag.bag), reasons.get(bag.bag))
        for bag in grade.bags
    )
    body.append("</body></html>")
    return "\n".join(body)


def write_kth_report(
    grade: KthGrade,
    path: Path,
    viewers: list[dict[str, Any]] | None = None,
    no_viewer: dict[str, str] | None = None,
) -> Path:
    path.write_text(kth_report_html(grade, viewers, no_viewer), encoding="utf-8")
    return path


# -- Berkeley lab 6 ----------------------------------------------------------------------------

DIFF_NEAR = (255, 205, 120)  # differs by at most one update step


def berkeley_diff_rgb(mine: np.ndarray, right: np.ndarray, step: float) -> np.ndarray:
    """Voxel by voxel, x to the right and y up: the correct map's grey where the two agree,
    light orange where they differ by at most `step`, DIFF_EXTRA where the submission's voxel is
    more occupied by more than `step`, DIFF_MISSING where it is more free."""
    mine = np.nan_to_num(np.asarray(mine, dtype=np.float64), nan=0.0)
    right = np.asarray(right, dtype=np.float64)
    rgb = berkeley_map_rgb(right).transpose(1, 0, 2)[:, ::-1].copy()  # back to [ii, jj]
    gap = mine - right
    rgb[(np.abs(gap) > EXACT) & (np.abs(gap) <= step + EXACT)] = DIFF_NEAR
    rgb[gap > step + EXACT] = DIFF_EXTRA
    rgb[gap < -step - EXACT] = DIFF_MISSING
    return np.ascontiguousarray(rgb.transpose(1, 0, 2)[::-1])


def _cells(shape: tuple[int, ...], pixels: int = 300) -> int:
    return max(1, pixels // max(shape))


def _berkeley_img(rgb: np.ndarray, caption: str, width: int = 300) -> str:
    data = base64.b64encode(png_bytes(rgb)).decode()
    return (
        f'<figure><img style="width: {width}px" alt="{html.escape(caption)}" '
        f'src="data:image/png;base64,{data}"><figcaption>{html.escape(caption)}</figcaption>'
        "</figure>"
    )


def _verdict(passed: bool) -> str:
    return '<span class="pass">passed</span>' if passed else '<span class="fail">failed</span>'


def _result_row(result: Result) -> str:
    detail = html.escape(result.detail).replace("\n", "<br>")
    role = _role_cell(Role(result.role, result.points))
    return (
        f"<tr><td>{html.escape(result.name)}</td><td>{_verdict(result.passed)}</td>{role}"
        f"<td>{detail}</td></tr>"
    )


def _parameter_table(grade: BerkeleyGrade) -> str:
    runs = grade.of(ParameterResult)
    if not runs:
        return ""
    head = "".join(
        f"<th>expected{' (overrides)' if r.overrides else ''}</th><th>yours</th>" for r in runs
    )
    rows = [f"<table><tr><th>attribute</th><th>from</th>{head}</tr>"]
    for k, row in enumerate(runs[0].rows):
        cells = [f"<td><code>self.{row.expected.attribute}</code></td>"]
        cells.append(f"<td><code>{html.escape(row.expected.source)}</code></td>")
        for run in runs:
            theirs = run.rows[k]
            got = theirs.got.show() if theirs.got is not None else "not set"
            mark = "pass" if not theirs.problem else "fail"
            cells.append(f"<td>{html.escape(theirs.expected.show())}</td>")
            cells.append(f"<td class='{mark}'>{html.escape(got)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _scenario_section(result: ScenarioResult, link: str = "") -> str:
    parts = [
        f"<h3>{html.escape(result.scenario.title)}: {_verdict(result.passed)}</h3>",
        f"<p>{html.escape(result.scenario.checks)}.</p>",
        link,
    ]
    if result.rows:
        parts.append("<table><tr><th>voxel (ii, jj)</th><th>expected</th><th>yours</th></tr>")
        parts.extend(
            f"<tr><td>({r.ii}, {r.jj})</td><td>{r.expected:+.4f}</td>"
            f"<td class='{'pass' if r.right else 'fail'}'>{r.got:+.4f}</td></tr>"
            for r in result.rows
        )
        parts.append("</table>")
        if result.differing > sum(not r.right for r in result.rows):
            parts.append(f"<p>{result.differing} voxels differ in all.</p>")
    if not result.passed:
        parts.append(f"<pre>{html.escape(result.detail)}</pre>")
        if result.mine is not None and result.right is not None:
            scale = _cells(result.right.shape, 160)
            parts.append(_berkeley_img(berkeley_map_rgb(_finite(result.mine), scale), "yours", 160))
            parts.append(_berkeley_img(berkeley_map_rgb(result.right, scale), "expected", 160))
            if result.mine.shape == result.right.shape:
                diff = berkeley_diff_rgb(result.mine, result.right, _STEP)
                parts.append(_berkeley_img(_scaled(diff, scale), "difference", 160))
    return "\n".join(parts)


def _finite(grid: np.ndarray) -> np.ndarray:
    return np.nan_to_num(np.asarray(grid, dtype=np.float64), nan=0.0)


def _scaled(rgb: np.ndarray, scale: int) -> np.ndarray:
    return np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1)


def _bag_figures(result: BagResult, right_name: str, link: str = "") -> str:
    title = html.escape(result.bag) + (" (hidden bag)" if result.hidden else "")
    parts = [f"<h3>{title}: {_verdict(result.passed)}</h3>"]
    parts.append(f"<p>{html.escape(result.detail).replace(chr(10), '<br>')}</p>")
    parts.append(link)
    if result.mine is None or result.right is None:
        return "\n".join(parts)
    parts.append(
        _berkeley_img(
            berkeley_map_figure(_finite(result.mine), result.bounds, "yours"), "yours", 360
        )
    )
    parts.append(
        _berkeley_img(berkeley_map_figure(result.right, result.bounds, right_name), right_name, 360)
    )
    if result.mine.shape == result.right.shape:
        parts.append(_berkeley_img(berkeley_bag_diff(result.mine, result.right), "difference"))
    return "\n".join(parts)


_STEP = abs(logit(0.7))


def berkeley_bag_diff(mine: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The difference image of a bag's map (the launch defaults' update step), about 300 pixels
    wide: each voxel a square."""
    return _scaled(berkeley_diff_rgb(mine, right, _STEP), _cells(right.shape))


# the form of the lab a Berkeley submission was graded in, as the report says it
FORM_LINE = {
    1: "ROS 1 form (rospy; the node run as roslaunch mapping demo.launch runs it).",
    2: "ROS 2 form (rclpy; the node run as ros2 launch mapping demo.launch.xml runs it: "
    "checkpoint 1 also checks that the node declares every parameter the launch passes, and "
    "has no Initialize()-False tests).",
}


def _berkeley_viewer_links(
    grade: BerkeleyGrade,
    viewers: list[dict[str, Any]] | None,
    no_viewer: dict[str, str] | None,
) -> dict[str, str]:
    """Each targeted scan's and visible bag's replay link (or why it has none), by result name."""
    pages = {entry["run"]: entry for entry in viewers or []}
    reasons = no_viewer or {}
    links = {}
    for result in grade.results:
        if isinstance(result, ScenarioResult):
            run = result.scenario.name
        elif isinstance(result, BagResult) and not result.hidden:
            run = result.bag
        else:
            continue
        links[result.name] = viewer_link(pages.get(run), reasons.get(run))
    return links


def berkeley_report_html(
    grade: BerkeleyGrade,
    heading: str = "occupancy grid",
    viewers: list[dict[str, Any]] | None = None,
    no_viewer: dict[str, str] | None = None,
) -> str:
    """The report of a grading, naming what the maps were compared with as the grade does (the
    reference, or in the self-check the shipped correct maps); `viewers` (results.json's
    extra_data.viewers) and `no_viewer` (per run without a viewer, why) add each targeted
    scan's and bag's replay link."""
    links = _berkeley_viewer_links(grade, viewers, no_viewer)
    right_name = grade.compared_with
    checkpoints = grade.checkpoints
    gating = [r for r in grade.results if r.role == GATING]
    advice = [r for r in grade.results if r.role == ADVICE]
    total = sum(r.passed for r in gating)
    badges = " ".join(
        f"<span class='grade {'pass' if ok else 'fail'}'>Checkpoint {k} "
        f"{'passed' if ok else 'not passed'}</span><br>"
        for k, ok in checkpoints.items()
    )
    legend = " &nbsp; ".join(
        [
            _swatch(DIFF_NEAR, "differs by at most one update step"),
            _swatch(DIFF_EXTRA, "yours more occupied by more than one step"),
            _swatch(DIFF_MISSING, "yours more free by more than one step"),
        ]
    )
    body = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>Berkeley lab 6: {html.escape(grade.submission.name)}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>Berkeley lab 6: {html.escape(heading)}</h1>",
        f"<p>{html.escape(str(grade.submission))}</p>",
        f"<p>{FORM_LINE[grade.ros]}</p>",
        f"<p>{badges}</p>",
        f"<p>{total} of {len(gating)} gating tests passed (they decide the checkpoints); "
        f"{sum(r.passed for r in advice)} of {len(advice)} advice tests passed (reported with "
        "their hints, counted for nothing). The node runs with its package's own launch file "
        "when it has one, else the course's. Checkpoint 1: the parameters (launch defaults, "
        "command-line overrides, Initialize() False when one is missing). Checkpoint 2: "
        "targeted scans exactly, random_downsample statistically, and the bags within tolerance "
        "(at most "
        f"{grade.tolerance:.0%} of the updated voxels more than one update step off the "
        f"{right_name}'s, at most {grade.sign_tolerance:.0%} of another sign, none beyond the "
        "thresholds).</p>",
    ]
    body.extend(f"<div class='hint'>{html.escape(n)}</div>" for n in grade.notes)
    body.extend(f"<div class='hint'>{html.escape(h)}</div>" for h in grade.hints)
    body.append("<h2>Checkpoint 1: parameters</h2>")
    body.append("<table><tr><th>test</th><th></th><th>role</th><th>detail</th></tr>")
    body.extend(_result_row(r) for r in grade.results if r.checkpoint == "1")
    body.append("</table>")
    body.append("<h3>The attributes after Initialize()</h3>")
    body.append(_parameter_table(grade))
    body.append("<h2>Checkpoint 2: the map</h2>")
    body.append("<table><tr><th>test</th><th></th><th>role</th><th>detail</th></tr>")
    body.extend(_result_row(r) for r in grade.results if r.checkpoint == "2")
    body.append("</table>")
    body.append("<h3>Targeted scans (40 x 40 voxels of 0.2 m, every ray kept)</h3>")
    body.extend(_scenario_section(r, links.get(r.name, "")) for r in grade.of(ScenarioResult))
    body.append("<h3>The bags (launch defaults, random_downsample 1.0)</h3>")
    body.append(f"<p>Difference images: {legend}. Images have +y up.</p>")
    body.extend(_bag_figures(r, right_name, links.get(r.name, "")) for r in grade.of(BagResult))
    body.append(f"<p><small>Sandbox: {html.escape(grade.isolation_note)}</small></p>")
    body.append("</body></html>")
    return "\n".join(body)


def write_berkeley_report(
    grade: BerkeleyGrade,
    path: Path,
    heading: str = "occupancy grid",
    viewers: list[dict[str, Any]] | None = None,
    no_viewer: dict[str, str] | None = None,
) -> Path:
    path.write_text(berkeley_report_html(grade, heading, viewers, no_viewer), encoding="utf-8")
    return path

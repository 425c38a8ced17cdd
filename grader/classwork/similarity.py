"""Code similarity across a class: copydetect's winnowing (the MOSS algorithm) over the code the
students wrote, pair by pair, written as `similarity.csv` and a side-by-side `similarity.html`.

Each submission is reduced to the one file a student writes in the lab (DD2410's `mapping.py`,
Berkeley's `occupancy_grid_2d.py`), found as the grader finds it. copydetect tokenizes it with
identifiers, function and class names replaced by placeholders (so renamed variables still match)
and fingerprints every k-gram of the tokens; a pair's score is the fraction of one file's
fingerprints found in the other, so moving functions around changes nothing. The lab's template
file (the stubs and the code the lab gives as it is) is boilerplate: its fingerprints are left out
of every file, so nobody is flagged for the code everyone was handed.

This module reads source text only: it never imports, runs or unpickles a submission.
"""

from __future__ import annotations

import csv
import html
import io
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from occugrid import paths
from occugrid.errors import SubmissionError

if TYPE_CHECKING:
    from copydetect import CodeFingerprint

# copydetect's k-gram length and winnowing window, as measured on 34 real DD2410 solutions
# (../shared/facts/copydetect.md): a renamed copy scores 0.98 both ways, one author's two
# versions 0.78-0.85, independent solutions 0.7 and below.
NOISE_TOKENS = 25
WINDOW = 1
DEFAULT_THRESHOLD = 0.75
# Below this much own code (tokens outside the template) a student has hardly left the template,
# and any two such files share "all" of the little they wrote: such a pair is never flagged
# (one written line is about 60 tokens; the kit's E-level solution writes 320).
MIN_WRITTEN_TOKENS = 150


@dataclass(frozen=True)
class Source:
    """One submission's code: the name it is listed under, where it came from, its file."""

    name: str
    file: Path
    earlier: bool  # from an --against folder: compared with the class, not with its own kind


@dataclass(frozen=True)
class Pair:
    """Two submissions' overlap: `score_a` is the fraction of a's own code found in b."""

    a: Source
    b: Source
    score_a: float
    score_b: float
    shared_tokens: int
    written_a: int  # tokens of a's own code (outside the template)
    written_b: int
    slices_a: np.ndarray  # 2 x N character offsets of the shared passages in a's text
    slices_b: np.ndarray

    @property
    def score(self) -> float:
        return max(self.score_a, self.score_b)


@dataclass
class Similarity:
    """Every pair compared, those at or over the threshold, and the submissions left out."""

    lab: str
    threshold: float
    sources: list[Source]
    pairs: list[Pair]  # every pair compared, highest score first
    skipped: dict[str, str] = field(default_factory=dict)  # name -> why it was left out
    texts: dict[Path, str] = field(default_factory=dict)

    @property
    def flagged(self) -> list[Pair]:
        return [
            p
            for p in self.pairs
            if p.score >= self.threshold and min(p.written_a, p.written_b) >= MIN_WRITTEN_TOKENS
        ]


def student_file(lab: str, submission: Path) -> Path:
    """The file of a submission the student wrote, found as `grade` finds it."""
    if lab == "kth":
        from grader.kth.grade import find_submission  # noqa: PLC0415  # keeps the command's --help fast

        return find_submission(submission)
    from grader.berkeley.grade import find_berkeley_submission  # noqa: PLC0415
    from occugrid.assignments.berkeley import resolve_package  # noqa: PLC0415

    return resolve_package(find_berkeley_submission(submission)).module


def template_files(lab: str) -> list[Path]:
    """The lab's template files: their stubs and given code are everybody's (Berkeley: the ROS 1
    form's module and the ROS 2 starter's, since a class may hand in either)."""
    if lab == "kth":
        return [paths.template_solution("kth")]
    from occugrid.assignments.berkeley import resolve_package  # noqa: PLC0415
    from occugrid.assignments.ros2_package import MODULE, PACKAGE, lab_package  # noqa: PLC0415

    return [resolve_package(None).module, lab_package() / PACKAGE / f"{MODULE}.py"]


def sources(
    lab: str, submissions: Mapping[str, Path], earlier: bool, strict: bool
) -> tuple[list[Source], dict[str, str]]:
    """Each submission's file; one that has none (or several) raises when `strict`, else is
    returned among the skipped with the reason."""
    found, skipped = [], {}
    for name, submission in submissions.items():
        try:
            found.append(Source(name, student_file(lab, submission), earlier))
        except SubmissionError as exc:
            if strict:
                raise
            skipped[name] = str(exc)
    return found, skipped


def _fingerprint(source: Source, boilerplate: np.ndarray) -> CodeFingerprint:
    from copydetect import CodeFingerprint  # noqa: PLC0415  # imports matplotlib: only when used

    try:
        return CodeFingerprint(
            str(source.file), NOISE_TOKENS, WINDOW, boilerplate=boilerplate, language="python"
        )
    except UnicodeDecodeError as exc:
        msg = f"{source.file}: not UTF-8 text ({exc.reason} at byte {exc.start}); save it as UTF-8"
        raise SubmissionError(msg) from exc


def compare(
    lab: str,
    class_sources: list[Source],
    earlier_sources: list[Source],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    skipped: dict[str, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Similarity:
    """Every pair of the class, and every student with every earlier submission, scored both
    ways with the template's fingerprints left out."""
    from copydetect import CodeFingerprint, compare_files  # noqa: PLC0415

    skipped = dict(skipped or {})
    templates = [
        CodeFingerprint(str(f), NOISE_TOKENS, WINDOW, language="python")
        for f in template_files(lab)
    ]
    # copydetect wants an array: the set `.hashes` is fails in np.intersect1d under numpy 2
    boilerplate = np.array(sorted(set().union(*(template.hashes for template in templates))))
    prints, kept = {}, []
    for source in [*class_sources, *earlier_sources]:
        try:
            prints[source] = _fingerprint(source, boilerplate)
        except SubmissionError as exc:
            skipped[source.name] = str(exc)
            continue
        kept.append(source)
    todo = [(a, b) for a, b in combinations(kept, 2) if not (a.earlier and b.earlier)]
    pairs = []
    for done, (a, b) in enumerate(todo, start=1):
        fa, fb = prints[a], prints[b]
        shared, (score_a, score_b), (slices_a, slices_b) = compare_files(fa, fb)
        written = int(fa.token_coverage), int(fb.token_coverage)
        pairs.append(
            Pair(a, b, float(score_a), float(score_b), int(shared), *written, slices_a, slices_b)
        )
        if progress is not None:
            progress(done, len(todo))
    pairs.sort(key=lambda p: (-p.score, p.a.name, p.b.name))
    texts = {s.file: prints[s].raw_code for s in kept}
    return Similarity(lab, threshold, [*class_sources, *earlier_sources], pairs, skipped, texts)


def find_similar(
    lab: str,
    found: list[Source],
    earlier: list[Source],
    threshold: float,
    skipped: dict[str, str] | None = None,
) -> Similarity:
    """`compare` with a progress bar on a terminal."""
    bar = tqdm(total=0, desc="comparing", unit="pair", disable=not sys.stderr.isatty())

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    try:
        return compare(lab, found, earlier, threshold=threshold, skipped=skipped, progress=progress)
    finally:
        bar.close()


# -- output -----------------------------------------------------------------------------------

CSV_COLUMNS = ("student_a", "student_b", "score_a", "score_b", "shared_tokens", "file_a", "file_b")


def write_csv(result: Similarity, path: Path) -> Path:
    """similarity.csv: the flagged pairs, highest first; score_a is the fraction of a's own
    code found in b's, score_b the other way."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(CSV_COLUMNS)
    for p in result.flagged:
        writer.writerow(
            [
                p.a.name,
                p.b.name,
                f"{p.score_a:.3f}",
                f"{p.score_b:.3f}",
                p.shared_tokens,
                p.a.file,
                p.b.file,
            ]
        )
    path.write_text(buffer.getvalue(), encoding="utf-8")
    return path


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
.pair { display: grid; grid-template-columns: minmax(0, 1fr) minmax(0, 1fr); gap: 1em; }
pre { background: #f6f8fa; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
mark { background: #ffd54f; }
table { border-collapse: collapse; } td, th { padding: 0.3em 0.8em; border-bottom: 1px solid #ddd;
  text-align: left; }
"""


def _highlighted(text: str, slices: np.ndarray) -> str:
    from copydetect.utils import highlight_overlap  # noqa: PLC0415

    if slices.size == 0:
        return html.escape(text)
    marked, _ = highlight_overlap(text, slices, "<mark>", "</mark>", escape_html=True)
    return marked


def pairs_table(result: Similarity, link: str = "") -> str:
    """The flagged pairs as an HTML table (the class report shows it too); `link` is the page
    the pairs' anchors are on."""
    if not result.flagged:
        return f"<p>No pair at or over the threshold {result.threshold:.2f}.</p>"
    rows = ["<table><tr><th>a</th><th>b</th><th>of a in b</th><th>of b in a</th></tr>"]
    for k, p in enumerate(result.flagged):
        rows.append(
            f"<tr><td><a href='{link}#pair-{k}'>{html.escape(p.a.name)}</a></td>"
            f"<td>{html.escape(p.b.name)}</td><td>{p.score_a:.2f}</td><td>{p.score_b:.2f}</td></tr>"
        )
    rows.append("</table>")
    return "\n".join(rows)


def html_report(result: Similarity) -> str:
    """similarity.html: the flagged pairs side by side, the shared passages highlighted."""
    class_count = sum(not s.earlier for s in result.sources)
    earlier_count = len(result.sources) - class_count
    body = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>Code similarity ({result.lab})</title><style>{_STYLE}</style></head><body>",
        f"<h1>Code similarity: {result.lab}</h1>",
        f"<p>{class_count} submissions of the class"
        + (f" and {earlier_count} earlier ones" if earlier_count else "")
        + f"; {len(result.pairs)} pairs compared; {len(result.flagged)} at or over "
        f"{result.threshold:.2f}. A score is the fraction of one file's own code (the "
        "template's left out, names normalized) found in the other's. A high score is a "
        "reason to read both files, not a verdict.</p>",
        pairs_table(result),
    ]
    if result.skipped:
        body.append("<h2>Left out</h2><ul>")
        body.extend(
            f"<li>{html.escape(n)}: {html.escape(why)}</li>" for n, why in result.skipped.items()
        )
        body.append("</ul>")
    for k, p in enumerate(result.flagged):
        body.append(
            f"<h2 id='pair-{k}'>{html.escape(p.a.name)} and {html.escape(p.b.name)}: "
            f"{p.score_a:.2f} of a in b, {p.score_b:.2f} of b in a</h2><div class='pair'>"
        )
        for source, slices in ((p.a, p.slices_a), (p.b, p.slices_b)):
            body.append(
                f"<div><p><code>{html.escape(str(source.file))}</code></p>"
                f"<pre>{_highlighted(result.texts[source.file], slices)}</pre></div>"
            )
        body.append("</div>")
    body.append("</body></html>")
    return "\n".join(body)


def write_reports(result: Similarity, out: Path) -> tuple[Path, Path]:
    """similarity.csv and similarity.html in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    page = out / "similarity.html"
    page.write_text(html_report(result), encoding="utf-8")
    return write_csv(result, out / "similarity.csv"), page

"""The HTML report: every study's figures and tables on one page.

A study's result exposes ``report_items() -> list[ReportItem]``; paths are
relative to the study's output folder. :func:`write_report` collects the
sections into ``index.html``.
"""

from __future__ import annotations

import csv
import html
from dataclasses import dataclass
from pathlib import Path

from flexmbs.app.simulate import atomic_write_text

__all__ = ["ReportItem", "ReportSection", "write_report", "table_html"]


@dataclass(frozen=True)
class ReportItem:
    """One figure (PNG path), table (CSV path) or paragraph (text) of a report.

    Parameters
    ----------
    kind
        ``"figure"``, ``"table"`` or ``"text"``.
    title
        Caption or heading.
    path
        Relative path (figures and tables).
    text
        Paragraph text (``kind="text"``) or a note under a figure/table.
    """

    kind: str
    title: str
    path: str = ""
    text: str = ""


@dataclass(frozen=True)
class ReportSection:
    """A study's part of the report."""

    title: str
    folder: str
    items: list[ReportItem]


def table_html(csv_path: Path) -> str:
    """An HTML table from a CSV file (first row = header)."""
    with open(csv_path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return "<p>(empty table)</p>"
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eee; }
img { max-width: 100%; border: 1px solid #ddd; }
.note { color: #555; font-size: 0.9em; }
"""


def write_report(out_dir: str | Path, sections: list[ReportSection], title: str = "flexmbs report") -> Path:
    """Write ``out_dir/index.html`` linking every section's figures and tables.

    Returns
    -------
    Path
        The index file.
    """
    out = Path(out_dir)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>"]
    parts.append("<ul>" + "".join(f"<li><a href='#{html.escape(s.folder)}'>{html.escape(s.title)}</a></li>" for s in sections) + "</ul>")
    for sec in sections:
        parts.append(f"<h2 id='{html.escape(sec.folder)}'>{html.escape(sec.title)}</h2>")
        for item in sec.items:
            rel = f"{sec.folder}/{item.path}" if item.path else ""
            if item.kind == "figure":
                parts.append(f"<h3>{html.escape(item.title)}</h3><img src='{html.escape(rel)}' alt='{html.escape(item.title)}'>")
            elif item.kind == "table":
                parts.append(f"<h3>{html.escape(item.title)}</h3>" + table_html(out / rel)
                             + f"<p class='note'><a href='{html.escape(rel)}'>{html.escape(rel)}</a></p>")
            else:
                parts.append(f"<h3>{html.escape(item.title)}</h3>" if item.title else "")
            if item.text:
                parts.append(f"<p class='note'>{html.escape(item.text)}</p>")
    parts.append("</body></html>")
    index = out / "index.html"
    atomic_write_text(index, "\n".join(parts))
    return index


def csv_text(rows: list[dict], digits: int = 4, none: str = "n/a") -> str:
    """CSV of a list of row dicts (header = union of keys in order); floats with ``digits`` significant digits,
    None and non-finite numbers as ``none`` (default ``n/a``), lists joined with ``; ``."""
    import io
    import math

    def fmt(v):
        if v is None:
            return none
        if isinstance(v, float):
            return f"{v:.{digits}g}" if math.isfinite(v) else none
        if isinstance(v, (list, tuple)):
            return "; ".join(fmt(x) for x in v)
        return v

    buf = io.StringIO()
    if rows:
        keys: dict[str, None] = {}
        for r in rows:
            keys.update(dict.fromkeys(r))
        w = csv.DictWriter(buf, fieldnames=list(keys))
        w.writeheader()
        for r in rows:
            w.writerow({k: fmt(v) for k, v in r.items()})
    return buf.getvalue()


def study_main(run, title: str, argv: list[str] | None = None) -> int:
    """Command line of a study script: ``python studies/NAME.py --out DIR [--quick]``."""
    import argparse
    import sys

    from flexmbs.app.progress import Progress

    ap = argparse.ArgumentParser(description=title)
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--quick", action="store_true", help="quick mode (reduced sweeps)")
    args = ap.parse_args(argv)
    run(args.out, quick=args.quick, progress=Progress())
    print(f"wrote {args.out}", file=sys.stderr)
    return 0

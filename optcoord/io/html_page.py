"""The one look of optcoord's HTML outputs: the demo page, the optimality report and the
campaign summary share this stylesheet, page template and table.

Every page is self-contained (its stylesheet inline, its figures embedded or linked relative to
the page), is readable at 1280 pixels without scrolling sideways (wide tables scroll inside
their box, code wraps), and prints numbers rounded: :func:`number` gives a float with a
column's significant digits (4 unless the column says otherwise), so a page never shows
``0.4546899426784788``.  Tables of raw data (a matrix a user may copy) carry the class ``raw``
and are printed in full.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "DIGITS",
    "STYLE",
    "Markup",
    "figure",
    "note",
    "number",
    "page",
    "shown_path",
    "table",
]

DIGITS = 4
"""Significant digits of a float in a table cell or sentence unless its column asks for more."""

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1f2328;
       max-width: 72em; margin: 0 auto; padding: 1.5em 1.5em 4em; line-height: 1.45;
       overflow-wrap: anywhere; }
h1 { font-size: 1.7em; margin-bottom: 0.2em; }
h2 { font-size: 1.3em; border-bottom: 1px solid #d0d7de; padding-bottom: 0.2em;
     margin-top: 1.6em; }
h3 { font-size: 1.05em; margin-top: 1.2em; }
p.lead { color: #57606a; margin-top: 0; }
nav.contents { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px;
               padding: 0.5em 1em; margin: 1em 0; }
nav.contents ol { margin: 0.3em 0; padding-left: 1.4em; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.6em 0; }
table { border-collapse: collapse; font-size: 0.92em; }
th, td { border: 1px solid #d0d7de; padding: 0.3em 0.6em; text-align: left;
         vertical-align: top; overflow-wrap: normal; }
th { background: #f6f8fa; font-weight: 600; }
tr:nth-child(even) td { background: #fbfbfc; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
code, pre { font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, monospace;
            font-size: 0.9em; }
code { background: #f6f8fa; padding: 0.05em 0.3em; border-radius: 4px; }
pre { background: #f6f8fa; padding: 0.6em; border-radius: 6px; white-space: pre-wrap;
      max-width: 100%; }
img { max-width: 100%; height: auto; }
figure { margin: 1em 0; }
figcaption { color: #57606a; font-size: 0.9em; }
.row { display: flex; flex-wrap: wrap; gap: 2em; align-items: flex-start; }
.row > * { min-width: 0; max-width: 100%; }
.note, .why, .fails { border-left: 4px solid #d4a72c; background: #fff8e0;
                      padding: 0.4em 0.8em; margin: 0.6em 0; }
.fails { border-left-color: #cf222e; background: #ffebe9; }
.holds { color: #1a7f37; font-weight: 600; }
.broken { color: #cf222e; font-weight: 600; }
dl.terms dt { font-weight: 600; margin-top: 0.4em; }
dl.terms dd { margin-left: 1.5em; }
"""
"""The stylesheet every page carries inline."""


def shown_path(path: str, page_dir: str | Path) -> tuple[str, bool]:
    """A file as a page names it, and whether that name is relative to the page: the path
    relative to the page's directory when it climbs at most two levels, else the file's name
    alone (an absolute path says where the machine keeps it, not what it is)."""
    try:
        relative = os.path.relpath(path, page_dir)
    except ValueError:  # another drive (Windows)
        return Path(path).name, False
    if relative.split(os.sep).count("..") <= 2:
        return relative, True
    return Path(path).name, False


def number(value: Any, digits: int = DIGITS) -> str:
    """``value`` as a page prints it: a float to ``digits`` significant digits (``g`` format:
    no trailing zeros, an exponent outside 1e-4..1e``digits``), an int or a string as it is,
    ``None`` as an en dash, a bool as yes/no and a non-finite float as ``inf``/``nan``."""
    if value is None:
        return "\u2013"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.{digits}g}"
    return str(value)


def _cell(value: Any, digits: int) -> str:
    if isinstance(value, Markup):
        return f"<td>{value.text}</td>"
    numeric = isinstance(value, int | float) and not isinstance(value, bool)
    css = ' class="num"' if numeric else ""
    return f"<td{css}>{html.escape(number(value, digits))}</td>"


class Markup:
    """A table cell or text already written as HTML (a link, a code span): not escaped."""

    def __init__(self, text: str) -> None:
        self.text = text


def table(
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    digits: int | Sequence[int] = DIGITS,
    raw: bool = False,
) -> str:
    """An HTML table in a box that scrolls sideways when wider than the page.

    Parameters
    ----------
    header
        The column titles (plain text).
    rows
        The cells: floats are printed by :func:`number` (right-aligned), other values as
        text, escaped; a :class:`Markup` cell is written as it is.
    digits
        Significant digits of the floats, one for every column or one per column.
    raw
        A table of raw data (class ``raw``): the browser test does not count its numbers'
        digits; give ``digits`` high enough to keep them.
    """
    per_column = [digits] * len(header) if isinstance(digits, int) else list(digits)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(_cell(v, d) for v, d in zip(r, per_column, strict=True)) + "</tr>"
        for r in rows
    )
    css = ' class="raw"' if raw else ""
    return f'<div class="scroll"><table{css}><tr>{head}</tr>{body}</table></div>'


def note(text: str, kind: str = "note") -> str:
    """A sentence set apart: ``note`` (an explanation), ``why`` (a declared difference) or
    ``fails`` (a result that reads like a failure, with what it means). ``text`` is plain."""
    return f'<p class="{kind}">{html.escape(text)}</p>'


def figure(src: str, caption: str) -> str:
    """An image (a relative path or a ``data:`` URI) with its caption."""
    alt = html.escape(caption)
    return f'<figure><img alt="{alt}" src="{src}"><figcaption>{alt}</figcaption></figure>'


def page(
    title: str,
    body: str,
    *,
    lead: str = "",
    contents: Sequence[tuple[str, str]] = (),
) -> str:
    """A whole HTML document: the title, an optional lead sentence (plain text) and table of
    contents (``(anchor, label)`` pairs, linking to ``id`` attributes in ``body``), then
    ``body`` (HTML)."""
    toc = ""
    if contents:
        items = "".join(
            f'<li><a href="#{html.escape(a)}">{html.escape(label)}</a></li>'
            for a, label in contents
        )
        toc = f'<nav class="contents"><b>Contents</b><ol>{items}</ol></nav>'
    lead_html = f'<p class="lead">{html.escape(lead)}</p>' if lead else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title>"
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<style>{STYLE}</style></head>\n<body>\n<h1>{html.escape(title)}</h1>{lead_html}"
        f"{toc}\n{body}\n</body></html>\n"
    )

"""index.html: the table and the figures on one page."""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mintorque.report.table import COLUMNS, cells

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1300px; color: #222; }
table { border-collapse: collapse; font-size: 0.85em; margin-bottom: 2em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; white-space: pre-line; }
tr.diverged td { background: #fde0e0; }
figure { margin: 1em 0 2.5em; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #555; }
"""


def _table(rows: Sequence[dict[str, Any]]) -> str:
    head = "".join(f"<th>{html.escape(header)}</th>" for _, header, _ in COLUMNS)
    body = []
    for row in rows:
        tds = "".join(f"<td>{html.escape(cell)}</td>" for cell in cells(row))
        css = ' class="diverged"' if row.get("diverged") else ""
        body.append(f"<tr{css}>{tds}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def write_index(
    path: Path,
    title: str,
    intro: str,
    rows: Sequence[dict[str, Any]],
    sections: Sequence[tuple[str, Sequence[tuple[str, str]]]],
) -> None:
    """Write the page: a title, an introduction, the metrics table and captioned figures.

    `sections` is a list of (heading, [(image path relative to the page, caption), ...]). Images
    are shown at most as wide as the page; each PNG links to itself at full size (an animation
    plays at its own size, which fits the page).
    """
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p>",
        "<h2>Metrics</h2>",
        _table(rows),
        "<p>All metrics per run, with per-joint peaks: <a href='metrics.csv'>metrics.csv</a>.</p>",
    ]
    for heading, figures in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        for src, caption in figures:
            link, text = html.escape(src), html.escape(caption)
            image = f"<img src='{link}' alt='{text}'>"
            if src.endswith(".png"):  # a figure the page may show smaller: a click shows it whole
                image = f"<a href='{link}' title='full size'>{image}</a>"
                text += f" (<a href='{link}'>full size</a>)"
            parts.append(f"<figure>{image}<figcaption>{text}</figcaption></figure>")
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")

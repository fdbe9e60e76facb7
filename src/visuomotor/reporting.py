r"""Report building blocks: headings, paragraphs, lists, code, tables and figures that render to Markdown and to
self-contained HTML (figures referenced relatively), and the atomic PNG writer. Every benchmark report — servo,
contact, cell, disassembly, teleoperation, perception, RL — assembles a list of these blocks; the module depends on
nothing in the package but :mod:`visuomotor.io`, so reports of any layer can use it.
"""

from __future__ import annotations

import html
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from visuomotor.io import chmod_default

DPI = 110
DASH = "—"


# ==== numbers ======================================================================================================
def _num(v: Any) -> float | None:
    """``v`` as a finite float, else ``None``."""
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def fmt(v: Any, spec: str = ".3g", unit: str = "") -> str:
    f = _num(v)
    return DASH if f is None else f"{f:{spec}}{unit}"


# ==== block model ==================================================================================================
@dataclass
class Cell:
    text: str
    kind: str = ""  # "", "good", "bad", "warn", "muted"


@dataclass
class Heading:
    text: str
    level: int = 2
    anchor: str = ""


@dataclass
class Para:
    text: str
    kind: str = ""  # "", "note", "warn", "good"


@dataclass
class Bullets:
    items: list[str]


@dataclass
class Code:
    text: str


@dataclass
class Table:
    columns: list[str]
    rows: list[list[str | Cell]]
    caption: str = ""


@dataclass
class Image:
    src: str  # relative to the report
    caption: str = ""


Block = Heading | Para | Bullets | Code | Table | Image


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def _cell(c: str | Cell) -> Cell:
    return c if isinstance(c, Cell) else Cell(str(c))


def _inline_html(text: str) -> str:
    """Escape, then render the two inline marks the report uses: ``code`` and **bold**."""
    s = html.escape(text, quote=False)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(blocks: list[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}")
        elif isinstance(b, Para):
            prefix = {"warn": "> **⚠** ", "note": "> ", "good": "> ✓ "}.get(b.kind, "")
            out.append(prefix + b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, Code):
            out.append(f"```\n{b.text}\n```")
        elif isinstance(b, Table):
            lines = [f"*{b.caption}*", ""] if b.caption else []
            lines.append("| " + " | ".join(_md_cell(c) for c in b.columns) + " |")
            lines.append("|" + "|".join("---" for _ in b.columns) + "|")
            for row in b.rows:
                lines.append("| " + " | ".join(_md_cell(_cell(c).text) for c in row) + " |")
            out.append("\n".join(lines))
        elif isinstance(b, Image):
            out.append(f"![{b.caption}]({b.src})" + (f"\n\n*{b.caption}*" if b.caption else ""))
    return "\n\n".join(out) + "\n"


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
h1{border-bottom:2px solid #333;padding-bottom:.2em}h2{border-bottom:1px solid #ccc;margin-top:2em;padding-bottom:.15em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right;white-space:nowrap}
th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}
tr:nth-child(even) td{background:#fafafa}
caption{caption-side:top;text-align:left;font-style:italic;padding:.2em 0;white-space:normal}
td.good{color:#176317}td.bad{color:#b00020;font-weight:600}td.warn{color:#a05a00}td.muted{color:#888}
p.note{background:#f4f7fb;border-left:4px solid #7a9cc6;padding:.4em .8em}
p.warn{background:#fff4f0;border-left:4px solid #d9480f;padding:.4em .8em;font-weight:600}
p.good{background:#f2faf2;border-left:4px solid #2f9e44;padding:.4em .8em}
figure{margin:1em 0 1.6em}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#444;font-style:italic}
code,pre{background:#f4f4f4;border-radius:3px}code{padding:0 .25em}pre{padding:.6em .8em;overflow-x:auto}
nav ul{columns:2}
"""


def render_html(blocks: list[Block], title: str) -> str:
    body: list[str] = []
    toc = [b for b in blocks if isinstance(b, Heading) and b.level == 2]
    for b in blocks:
        if isinstance(b, Heading):
            anchor = b.anchor or _slug(b.text)
            body.append(f'<h{b.level} id="{anchor}">{_inline_html(b.text)}</h{b.level}>')
            if b.level == 1 and toc:
                links = "".join(f'<li><a href="#{h.anchor or _slug(h.text)}">{_inline_html(h.text)}</a></li>'
                                for h in toc)
                body.append(f"<nav><ul>{links}</ul></nav>")
        elif isinstance(b, Para):
            cls = f' class="{b.kind}"' if b.kind else ""
            body.append(f"<p{cls}>{_inline_html(b.text)}</p>")
        elif isinstance(b, Bullets):
            body.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Code):
            body.append(f"<pre><code>{html.escape(b.text)}</code></pre>")
        elif isinstance(b, Table):
            parts = ["<table>"]
            if b.caption:
                parts.append(f"<caption>{_inline_html(b.caption)}</caption>")
            parts.append("<tr>" + "".join(f"<th>{_inline_html(c)}</th>" for c in b.columns) + "</tr>")
            for row in b.rows:
                tds = []
                for c in map(_cell, row):
                    cls = f' class="{c.kind}"' if c.kind else ""
                    tds.append(f"<td{cls}>{_inline_html(c.text)}</td>")
                parts.append("<tr>" + "".join(tds) + "</tr>")
            parts.append("</table>")
            body.append("".join(parts))
        elif isinstance(b, Image):
            cap = f"<figcaption>{_inline_html(b.caption)}</figcaption>" if b.caption else ""
            body.append(f'<figure><img src="{html.escape(b.src)}" alt="{html.escape(b.caption)}">{cap}</figure>')
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n<title>{html.escape(title)}</title>\n'
            f"<style>{_CSS}</style>\n</head>\n<body>\n" + "\n".join(body) + "\n</body>\n</html>\n")



def save_png(fig: Figure, path: Path) -> str:
    """Save ``fig`` atomically as ``path`` (PNG, :data:`DPI`); returns ``figures/<name>`` for the report."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=DPI, bbox_inches="tight")
        chmod_default(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return f"figures/{path.name}"

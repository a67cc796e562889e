"""Writing the report: ``numbers.json``, ``report.md`` and ``report.html`` from the sections.

:func:`write_report` takes the :class:`~magswim.reproduce.report.Section` s in the report's
order and the run's metadata, and writes the machine-readable numbers, the Markdown report and the
HTML report (figures inline, read from the output folder), each with the paper-vs-ours table
first and then every section with its figures.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import cast

from .._json import jsonable
from .report import BASES, Comparison, Section


def write_report(out: Path, sections: list[Section], meta: dict) -> dict:
    """Write ``numbers.json``, ``report.md`` and ``report.html`` into ``out``; returns the
    numbers (``{"meta": meta, "sections": {title: {"rows", "numbers", "figures"}}}``)."""
    numbers = {
        "meta": meta,
        "sections": {s.title: {"rows": [r.to_dict() for r in s.rows], "numbers": s.numbers,
                               "figures": [f.path for f in s.figures]}
                     for s in sections},
    }
    (out / "numbers.json").write_text(json.dumps(jsonable(numbers), indent=2))
    (out / "report.md").write_text(_markdown(sections, meta))
    (out / "report.html").write_text(_html(sections, meta, out))
    return numbers


def _difference_text(r: Comparison) -> str:
    def one(rel, ab):
        if rel is not None:
            return f"{100 * rel:+.2g} %" if abs(rel) < 0.01 else f"{100 * rel:+.1f} %"
        if ab is not None:
            return f"{ab:+.2g} (abs.)"
        return ""

    if isinstance(r.relative_difference, list) or isinstance(r.absolute_difference, list):
        # a comparison of lists has lists (or None) in both differences (report.row)
        n = len(cast(list, r.relative_difference or r.absolute_difference))
        rel = cast(list, r.relative_difference or [None] * n)
        ab = cast(list, r.absolute_difference or [None] * n)
        return ", ".join(one(a, b) for a, b in zip(rel, ab, strict=True))
    return one(r.relative_difference, r.absolute_difference)


def _anchor(path: str) -> str:
    return "fig-" + Path(path).stem.replace("_", "-")


def _cells(r: Comparison) -> tuple[str, str, str, str, str]:
    return r.quantity, r.paper, r.ours, _difference_text(r), r.basis


_HEADER = ("quantity", "paper", "ours", "difference", "basis", "note", "figure")


def _markdown(sections: list[Section], meta: dict) -> str:
    lines = ["# magswim reproduction of Grover et al.", "",
             f"magswim {meta['magswim_version']}, Python {meta['python']}; command: "
             f"`{meta['command']}`{' (quick mode)' if meta['quick'] else ''}", "",
             "## Paper vs ours", "",
             "Basis of each row: " + "; ".join(f"**{k}**: {v}" for k, v in BASES.items()) + ".",
             "Differences are (ours - paper) / paper where the paper gives a non-zero number.", "",
             "| " + " | ".join(_HEADER) + " |", "|" + "---|" * len(_HEADER)]
    for s in sections:
        for r in s.rows:
            q, p, o, d, b = _cells(r)
            fig = f"[{r.figure}]({r.figure})" if r.figure else ""
            cells = [q, p, o, d, b, r.note, fig]
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    for s in sections:
        lines += ["", f"## {s.title}", ""]
        if s.text:
            lines += [s.text, ""]
        for f in s.figures:
            lines += [f"<a id='{_anchor(f.path)}'></a>", "", f"![{f.caption}]({f.path})", "",
                      f"*{f.path}: {f.caption}*", ""]
    return "\n".join(lines) + "\n"


def _html(sections: list[Section], meta: dict, out: Path) -> str:
    e = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'>",
             "<title>magswim reproduction</title><style>body{font-family:sans-serif;"
             "max-width:1100px;margin:auto}table{border-collapse:collapse}td,th{border:1px solid"
             " #ccc;padding:4px 8px;font-size:85%;vertical-align:top}img{max-width:100%}"
             "figcaption{font-size:85%;color:#444}td.basis{white-space:nowrap}</style></head>"
             "<body>",
             "<h1>magswim reproduction of Grover et al.</h1>",
             f"<p>magswim {e(meta['magswim_version'])}, Python {e(meta['python'])}; command: "
             f"<code>{e(meta['command'])}</code>{' (quick mode)' if meta['quick'] else ''}</p>",
             "<h2>Paper vs ours</h2><p>Basis of each row: " +
             "; ".join(f"<b>{e(k)}</b>: {e(v)}" for k, v in BASES.items()) +
             ". Differences are (ours - paper) / paper where the paper gives a non-zero "
             "number.</p><table><tr>" + "".join(f"<th>{h}</th>" for h in _HEADER) + "</tr>"]
    for s in sections:
        parts.append(f"<tr><th colspan='{len(_HEADER)}' style='text-align:left'>"
                     f"{e(s.title)}</th></tr>")
        for r in s.rows:
            q, p, o, d, b = _cells(r)
            fig = (f"<a href='#{_anchor(r.figure)}'>{e(r.figure)}</a>" if r.figure else "")
            parts.append(f"<tr><td>{e(q)}</td><td>{e(p)}</td><td>{e(o)}</td><td>{e(d)}</td>"
                         f"<td class='basis'>{e(b)}</td><td>{e(r.note)}</td><td>{fig}</td>"
                         "</tr>")
    parts.append("</table>")
    for s in sections:
        parts.append(f"<h2>{e(s.title)}</h2>")
        if s.text:
            parts.append(f"<p>{e(s.text)}</p>")
        for f in s.figures:
            data = base64.b64encode((out / f.path).read_bytes()).decode()
            parts.append(f"<figure id='{_anchor(f.path)}'><img src='data:image/png;base64,"
                         f"{data}' alt='{e(f.path)}'><figcaption>{e(f.path)}: {e(f.caption)}"
                         "</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)

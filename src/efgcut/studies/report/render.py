"""The report as Markdown and as a self-contained HTML page, both from its structured parts."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Section:
    """A titled table after the per-rake tables, with a paragraph above it."""

    title: str
    text: str
    columns: list[str]
    lines: list[list[str]]


@dataclass(frozen=True)
class Report:
    """What a report says: its title, the paragraphs above the figures, the figures (PNG bytes by
    file name), the tables per rake with their columns, and the failed cases (id, error)."""

    title: str
    paragraphs: list[str]
    figures: dict[str, bytes]
    tables: list[tuple[float, list[list[str]]]]
    columns: list[str]
    failed: list[tuple[str, str]] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)


def markdown(report: Report) -> str:
    md = [f"# {report.title}", ""]
    for text in report.paragraphs:
        md += [text, ""]
    for name in report.figures:
        md += [f"![{name}]({name})", ""]
    head = report.columns
    for rake, lines in report.tables:
        md += [f"## Rake {rake:g} deg", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(line) + " |" for line in lines]
        md.append("")
    for sec in report.sections:
        md += [
            f"## {sec.title}",
            "",
            sec.text,
            "",
            "| " + " | ".join(sec.columns) + " |",
            "|" + "---|" * len(sec.columns),
        ]
        md += ["| " + " | ".join(cell.replace("|", "/") for cell in line) + " |" for line in sec.lines] + [""]
    if report.failed:
        md += ["## Failed cases", ""] + [f"- `{cid}`: {error}" for cid, error in report.failed] + [""]
    return "\n".join(md)


STYLE = (
    "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
    "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}</style>"
)


def html_page(report: Report) -> str:
    """The page with its figures inline (data: URLs), so that it is one file to pass on."""
    page = [
        "<!doctype html><html><head><meta charset='utf-8'><title>efgcut report</title>",
        f"{STYLE}</head><body>",
        f"<h1>{html.escape(report.title)}</h1>",
        *(f"<p>{html.escape(text)}</p>" for text in report.paragraphs),
    ]
    for name, data in report.figures.items():
        page.append(f"<p><img alt='{name}' src='data:image/png;base64,{base64.b64encode(data).decode()}'></p>")
    for rake, lines in report.tables:
        head = "".join(f"<th>{h}</th>" for h in report.columns)
        page.append(f"<h2>Rake {rake:g} deg</h2><table><tr>{head}</tr>")
        page += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in line) + "</tr>" for line in lines]
        page.append("</table>")
    for sec in report.sections:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in sec.columns)
        page.append(f"<h2>{html.escape(sec.title)}</h2><p>{html.escape(sec.text)}</p><table><tr>{head}</tr>")
        page += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in line) + "</tr>" for line in sec.lines]
        page.append("</table>")
    if report.failed:
        items = "".join(f"<li>{html.escape(cid)}: {html.escape(error)}</li>" for cid, error in report.failed)
        page.append(f"<h2>Failed cases</h2><ul>{items}</ul>")
    page.append("</body></html>")
    return "\n".join(page)

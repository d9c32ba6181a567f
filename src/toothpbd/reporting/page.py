"""Self-contained, deterministic HTML pages around Bokeh layouts.

Every page the viewer and the HTML report write is one file: BokehJS is
embedded inline (:data:`bokeh.resources.INLINE`), so it opens with no network,
and the same inputs give the same bytes. Bokeh names its models with a process-wide
counter (``p1001``, ``p1002``, …) and its documents and page elements with random
UUIDs; :func:`canonical_ids` renames both by order of first appearance, which
depends only on the page's content.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from pathlib import Path

from bokeh.embed import file_html
from bokeh.models import Model
from bokeh.resources import INLINE
from jinja2 import Template

from toothpbd.io import atomic_path

_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
_MODEL_ID = re.compile(r'"id":"(p\d+)"')
_QUOTED_MODEL_ID = re.compile(r'"(p\d+)"')

CSS = """
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 14px; margin: 0 1.2em 2em;
       color: #222; display: block; height: auto; }
h1 { font-size: 1.5em; margin: 0.6em 0 0.2em; }
h2 { font-size: 1.2em; margin: 1.2em 0 0.3em; }
h3 { font-size: 1.05em; margin: 1em 0 0.3em; }
p.note { color: #555; margin: 0.2em 0; }
table { border-collapse: collapse; margin: 0.4em 0 0.8em; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.warn td { background: #fff4e0; }
.key span.sw { display: inline-block; width: 1.6em; height: 0.8em; margin: 0 0.3em 0 0.9em;
               vertical-align: middle; }
.key label { white-space: nowrap; }
#readout { font-family: "DejaVu Sans Mono", monospace; font-size: 12px; background: #f7f7f7;
           padding: 3px 6px; min-height: 1.4em; }
ul.problems li { color: #a00; }
"""

_TEMPLATE = Template("""{% extends base %}
{% block title %}{{ page_title }}{% endblock %}
{% block postamble %}<style>{{ css }}</style>{% endblock %}
{% block contents %}
{%- for kind, value in parts %}
{%- if kind == "html" %}
{{ value }}
{%- else %}
{{ embed(docs[0].roots[value]) }}
{%- endif %}
{%- endfor %}
{% endblock %}
{% block inner_body %}{{ super() }}{{ page_script }}{% endblock %}
""")


def esc(value: object) -> str:
    """``value`` as HTML text."""
    return html.escape(str(value), quote=True)


def canonical_ids(text: str) -> str:
    """Rename Bokeh's model ids and the page's UUIDs by order of first appearance.

    Model ids (``"p1234"``) become ``"p1"``, ``"p2"``, …; UUIDs become
    ``00000000-0000-4000-8000-000000000001``, … . Only quoted strings that Bokeh
    uses as a model id somewhere on the page are renamed.
    """
    uuids: dict[str, str] = {}
    for u in _UUID.findall(text):
        uuids.setdefault(u, f"00000000-0000-4000-8000-{len(uuids) + 1:012d}")
    text = _UUID.sub(lambda m: uuids[m.group(0)], text)
    known = set(_MODEL_ID.findall(text))
    ids: dict[str, str] = {}
    for i in _QUOTED_MODEL_ID.findall(text):
        if i in known:
            ids.setdefault(i, f"p{len(ids) + 1}")
    return _QUOTED_MODEL_ID.sub(
        lambda m: f'"{ids[m.group(1)]}"' if m.group(1) in ids else m.group(0), text)


def render_page(title: str, parts: Sequence[tuple[str, str | Model]],
                script: str = "") -> str:
    """One self-contained HTML page.

    Parameters
    ----------
    title : str
        The page's ``<title>``.
    parts : sequence of (kind, value)
        The body in order: ``("html", fragment)`` is written as is,
        ``("bokeh", model)`` embeds a Bokeh layout there.
    script : str
        JavaScript run after the Bokeh documents are embedded (without ``<script>``).
    """
    roots = [v for k, v in parts if k == "bokeh"]
    names = {}
    for i, root in enumerate(roots):
        if root.name is None:
            root.name = f"root{i}"
        names[id(root)] = root.name
    seq = [(k, v if k == "html" else names[id(v)]) for k, v in parts]
    text = file_html(roots, INLINE, title=title, template=_TEMPLATE, template_variables={
        "parts": seq, "css": CSS, "page_title": esc(title),
        "page_script": f"<script>\n{script}\n</script>" if script else ""})
    return canonical_ids(text)


def write_page(text: str, path: str | Path) -> Path:
    """Write a page atomically; return its path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def table(header: Sequence[str], rows: Sequence[Sequence[object]],
          numeric: Sequence[bool] | None = None, row_class: Sequence[str] | None = None,
          raw: Sequence[bool] | None = None) -> str:
    """An HTML table; cells are escaped unless their column is ``raw`` (already HTML)."""
    numeric = numeric or [False] * len(header)
    raw = raw or [False] * len(header)
    out = ["<table>", "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"]
    for i, row in enumerate(rows):
        cls = f' class="{row_class[i]}"' if row_class and row_class[i] else ""
        cells = []
        for value, num, is_raw in zip(row, numeric, raw, strict=True):
            text = value if is_raw else esc(fmt(value))
            cells.append(f'<td class="num">{text}</td>' if num else f"<td>{text}</td>")
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def fmt(value: object) -> str:
    """A cell value: floats to 4 significant digits, None and NaN as an en dash."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value != value:
            return "–"
        return f"{value:.4g}"
    return str(value)


def trials_per_arm_text(metrics: dict) -> str:
    """An FCE's trials per arm, or each arm's count where they differ (a lab's
    recordings, ``trials_per_arm`` null)."""
    if metrics.get("trials_per_arm") is not None:
        return str(metrics["trials_per_arm"])
    return ", ".join(f"{arm} {a['trials']}" for arm, a in (metrics.get("arms") or {}).items())

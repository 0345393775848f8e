"""The HTML report: one self-contained file (styles, script and pictures inline, no external URL):
a summary table of every finding, sortable by any column and filterable by severity and rule, then
per input its pictures (thumbnail, golden comparison with the FLIP error map, clusters, cage
influence, seam heat map), findings and fixes; with ``suture validate --views``, a link per input
to its ``suture view`` page in a folder beside the report (the one thing not inline)."""

from __future__ import annotations

import base64
from html import escape
from pathlib import Path
from urllib.parse import quote

from suture.pipeline.core.staging import atomic_write_text
from suture.pipeline.validate.results import AssetReport, ValidateResult

CAPTIONS = {
    "thumbnail": "rendered by suture",
    "render": "render",
    "golden": "golden image",
    "flip": "FLIP error against the golden image",
    "clusters": "cluster preview",
    "influence": "cage influence map",
    "seams": "seam heat map: cross-seam difference on the UV layout",
}

STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;width:100%}th,td{border:1px solid #ccc;padding:3px 6px;text-align:left;vertical-align:top}
th{background:#eee;cursor:pointer;user-select:none}tr.error td.sev{color:#b00;font-weight:bold}
tr.warning td.sev{color:#a60}tr.info td.sev{color:#468}.ok{color:#080}.failed{color:#b00}
figure{display:inline-block;margin:0 1em 1em 0;vertical-align:top}figcaption{font-size:12px;color:#555;max-width:320px}
section.asset{border-top:2px solid #ddd;margin-top:1.5em}.filters{margin:.8em 0}
"""

SCRIPT = """
(function () {
  const table = document.getElementById("findings");
  const body = table.tBodies[0];
  const severity = document.getElementById("severity-filter");
  const rule = document.getElementById("rule-filter");
  function filter() {
    const s = severity.value, r = rule.value.trim();
    for (const row of body.rows) {
      const show = (!s || row.dataset.severity === s) && (!r || row.dataset.rule.indexOf(r) >= 0);
      row.style.display = show ? "" : "none";
    }
  }
  severity.addEventListener("change", filter);
  rule.addEventListener("input", filter);
  table.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      const down = th.dataset.order !== "asc";
      th.dataset.order = down ? "asc" : "desc";
      const rows = Array.from(body.rows);
      rows.sort(function (a, b) {
        const x = a.cells[col].dataset.sort || a.cells[col].textContent;
        const y = b.cells[col].dataset.sort || b.cells[col].textContent;
        return (down ? 1 : -1) * x.localeCompare(y, undefined, {numeric: true});
      });
      rows.forEach(function (row) { body.appendChild(row); });
    });
  });
})();
"""

RANK = {"error": "0", "warning": "1", "info": "2"}


def _img(name: str, data: bytes) -> str:
    src = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    caption = CAPTIONS.get(name, name)
    return f'<figure><img src="{src}" alt="{escape(caption)}"><figcaption>{escape(caption)}</figcaption></figure>'


def _rows(result: ValidateResult) -> list[str]:
    rows = []
    for i, a in enumerate(result.assets):
        anchor = f"asset-{i}"
        if not a.readable:
            rows.append(f'<tr class="error" data-severity="error" data-rule="read"><td><a href="#{anchor}">{escape(a.input)}</a></td>'
                        f'<td class="sev" data-sort="0">error</td><td>read</td><td></td><td>{escape(a.problem or "")}</td></tr>')  # fmt: skip
        for f in a.findings:
            rows.append(f'<tr class="{f.severity}" data-severity="{f.severity}" data-rule="{escape(f.key)}">'
                        f'<td><a href="#{anchor}">{escape(a.input)}</a></td><td class="sev" data-sort="{RANK[f.severity]}">{f.severity}</td>'
                        f"<td>{escape(f.key)}</td><td>{escape(f.location)}</td><td>{escape(f.message)}</td></tr>")  # fmt: skip
    return rows


def _viewer(view: tuple[str | None, str | None]) -> str:
    href, problem = view
    if href is None:
        return f"<p>suture view: no page ({escape(problem or '')})</p>"
    return (f'<p class="viewer">suture view: <a href="{escape(quote(href))}">{escape(href)}</a> '
            "(the asset in WebGL2: plain bilinear, the continuity map, the baked texture; cluster, "
            "seam, cross-seam error and cage influence overlays)</p>")  # fmt: skip


def _section(i: int, a: AssetReport, view: tuple[str | None, str | None] | None = None) -> str:
    if not a.readable:
        status = f'<span class="failed">unreadable: {escape(a.problem or "")}</span>'
    elif a.errors:
        status = f'<span class="failed">FAILED</span>: {a.errors} errors, {a.warnings} warnings, {a.infos} infos'
    else:
        status = f'<span class="ok">ok</span>: {a.warnings} warnings, {a.infos} infos'
    parts = [f'<section class="asset" id="asset-{i}"><h2>{escape(a.input)}</h2><p>{status}; '
             f"{len(a.rules)} rules ran</p>"]  # fmt: skip
    if view is not None:
        parts.append(_viewer(view))
    parts += [_img(name, data) for name, data in a.pictures.items()]
    if a.golden and not a.golden.get("updated"):
        parts.append(
            f"<p>golden comparison: mean FLIP {a.golden['mean_flip']}, worst tile {a.golden['tile_flip']}</p>"
        )
    if a.fixes:
        items = "".join(
            f"<li>{escape(c.rule)} {escape(c.location)}: {escape(c.change)}</li>" for c in a.fixes
        )
        where = f" into {escape(a.fix_layer)}" if a.fix_layer else " (dry run: nothing written)"
        parts.append(f"<p>fixes{where}:</p><ul>{items}</ul>")
    return "".join(parts) + "</section>"


def html_report(result: ValidateResult, views: dict | None = None) -> str:
    """The report; ``views``: asset index -> (href of its viewer page relative to the report, or
    None and why there is none), the pages ``suture validate --views`` writes beside it."""
    views = views or {}
    t = result.totals
    summary = (f"{t['assets']} inputs: {t['failed']} failed, {t['unreadable']} unreadable; "
               f"{t['errors']} errors, {t['warnings']} warnings, {t['infos']} infos; exit code {result.exit_code}")  # fmt: skip
    notes = "".join(f"<p>{escape(w)}</p>" for w in result.warnings)
    head = "".join(f"<th>{c}</th>" for c in ("input", "severity", "rule", "location", "message"))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>suture validate</title>
<link rel="icon" href="data:,"><style>{STYLE}</style></head><body>
<h1>suture validate <span class="{"ok" if result.ok else "failed"}">{"ok" if result.ok else "FAILED"}</span></h1>
<p>profile {escape(result.profile)}; {summary}</p>{notes}
<div class="filters"><label>severity <select id="severity-filter"><option value="">all</option>
<option value="error">error</option><option value="warning">warning</option><option value="info">info</option></select></label>
<label>rule <input id="rule-filter" placeholder="e.g. geometry or gltf/khronos"></label></div>
<table id="findings"><thead><tr>{head}</tr></thead><tbody>
{chr(10).join(_rows(result))}
</tbody></table>
{chr(10).join(_section(i, a, views.get(i)) for i, a in enumerate(result.assets))}
<script>{SCRIPT}</script></body></html>
"""


def write_html(result: ValidateResult, path: Path, views: dict | None = None) -> None:
    atomic_write_text(Path(path), html_report(result, views))

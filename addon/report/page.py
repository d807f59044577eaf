"""The page around the sections: the HTML skeleton, the inline CSS and the sort script (nothing
fetched). The script only sorts tables (click a header, or ``report.html#sort=mean-desc`` sorts
Table 1 on load); without it every table reads in skeleton order."""
from __future__ import annotations

import os
from pathlib import Path

from .format import esc

FOOTER = ('<footer>Numbers: distances x10<sup>-3</sup> with 3 decimals, DTW cost with 6 '
          'significant digits, times in seconds with 3 decimals, all read from metrics.json; '
          'spread in degrees with 1 decimal. Exact values: metrics.json and distances.csv beside '
          'this page. Euler angles are derived from the averaged quaternions for display only.'
          '</footer>')

CSS = """
:root{--ink:#1d2430;--muted:#667085;--line:#e3e7ee;--bg:#f6f7f9;--card:#fff;--accent:#2f6fdb;
--bad:#b42318;--badbg:#fef3f2;--ok:#067647;--okbg:#ecfdf3;--warnbg:#fffaeb;--warn:#b54708}
*{box-sizing:border-box}
body{margin:0;background:var(--bg);color:var(--ink);font:14px/1.45 system-ui,-apple-system,
"Segoe UI",Roboto,"Helvetica Neue","DejaVu Sans",Arial,sans-serif}
header{background:#1d2430;color:#fff;padding:18px 28px}
header h1{margin:0;font-size:22px;font-weight:650}
header p{margin:4px 0 0;color:#c8d0dc;font-size:13px}
main{max-width:1220px;margin:0 auto;padding:18px 24px 40px}
section,.panel{background:var(--card);border:1px solid var(--line);border-radius:10px;
padding:14px 18px;margin:0 0 16px}
h2{font-size:17px;margin:0 0 6px}h3{font-size:15px;margin:0 0 6px}
h4{font-size:14px;margin:10px 0 4px}
.help{color:var(--muted);margin:0 0 10px;max-width:95ch}
.muted{color:var(--muted);font-weight:normal}
.cards{display:grid;grid-template-columns:repeat(5,1fr);gap:12px}
.card{border:1px solid var(--line);border-radius:8px;padding:10px 14px;background:#fbfcfe}
.card .label{color:var(--muted);font-size:12px;text-transform:uppercase;letter-spacing:.04em}
.card .value{font-size:22px;font-weight:650;margin:2px 0}
.card .value .num{font-size:18px}.card .sub{color:var(--muted);font-size:12px}
.swatch{display:inline-block;width:14px;height:4px;border-radius:2px;margin-right:8px;
vertical-align:middle}
.unit{font-size:12px;color:var(--muted);font-weight:normal}
.mode{margin:10px 0 0}
.pill{display:inline-block;padding:1px 8px;border-radius:99px;font-size:12px;font-weight:600;
background:#eef1f5}
.pill.ok{background:var(--okbg);color:var(--ok)}.pill.bad{background:var(--badbg);color:var(--bad)}
.notice{border-radius:8px;padding:10px 14px;margin:0 0 14px;border:1px solid}
.notice.bad{background:var(--badbg);border-color:#fecdca;color:var(--bad)}
.notice.warn{background:var(--warnbg);border-color:#fedf89;color:var(--warn)}
.two{display:grid;grid-template-columns:minmax(min-content,1fr) minmax(0,1fr);gap:16px;
align-items:start}
.two>section{margin:0}
.stack>section{margin:0 0 16px}
table{border-collapse:collapse;width:100%;font-variant-numeric:tabular-nums}
th,td{padding:4px 8px;border-bottom:1px solid var(--line);text-align:left;white-space:nowrap}
th{font-size:12px;color:var(--muted);font-weight:600;background:#fafbfc;position:relative}
table.sortable th{cursor:pointer;user-select:none}
table.sortable th:hover{color:var(--ink)}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
td.num{text-align:right}
tr.worst td{background:#fff4ed}tr.worst td:first-child{box-shadow:inset 3px 0 0 #e04f16}
.badge{display:inline-block;margin-left:6px;padding:0 6px;border-radius:99px;background:#e04f16;
color:#fff;font-size:11px;font-weight:600;vertical-align:1px}
td.barcell .track{display:inline-block;width:48px;height:9px;margin-right:8px;background:#f2f4f7;
border-radius:2px;vertical-align:middle;text-align:left;overflow:hidden}
td.barcell .bar{display:block;height:100%;background:#f79009;border-radius:2px}
td.barcell .v{display:inline-block;min-width:3.6em}
a{color:var(--accent);text-decoration:none}a:hover{text-decoration:underline}
.scroll{overflow-x:auto}
svg{max-width:100%;height:auto;font-family:inherit}
svg text{font-size:11px;fill:#344054}
svg .tick{font-size:10px;fill:#667085}svg .axlabel{font-size:10px;fill:#667085}
svg .collabel{font-size:11px}svg .collabel.worst{font-weight:700;fill:#c4320a}
svg .celltext{font-size:10px}
svg .plotbg{fill:#fff;stroke:#d0d5dd;stroke-width:.6}
svg .grid{stroke:#eaecf0;stroke-width:.6}
svg polyline{fill:none;stroke-linejoin:round;stroke-linecap:round}
svg .take{stroke-width:.9;opacity:.85}svg polyline.take:hover{stroke-width:2.4;opacity:1}svg circle.take{fill:#98a2b3}
svg .raw{stroke:#2f6fdb;stroke-width:1.3}svg circle.raw{fill:#2f6fdb}
svg .smooth{stroke:#d92d20;stroke-width:2}svg circle.smooth{fill:#d92d20}
svg .cost{stroke:#2f6fdb;stroke-width:1.6}svg .costpt{fill:#2f6fdb}svg .costpt.coarse{fill:#98a2b3}svg .stage{fill:#eef2f7}svg .stagelabel{font-size:9px;fill:#667085;text-anchor:middle}
svg .cell{stroke:#fff;stroke-width:1}
.legendrow{display:flex;align-items:center;gap:10px;margin-top:6px}
.plotlegend{display:flex;gap:6px;align-items:center;color:var(--muted);margin:0 0 8px}
.plotlegend .sw{display:inline-block;width:22px;height:0;border-top:3px solid;margin:0 4px 0 12px}
.sw.take{border-color:#a3bfe0;border-top-width:1px}.sw.raw{border-color:#2f6fdb}
.sw.smooth{border-color:#d92d20}
details.group{border-top:1px solid var(--line);padding:6px 0}
details.group>summary{cursor:pointer;font-weight:650;font-size:15px;padding:4px 0}
.bone{padding:2px 0 6px}
.plots{display:grid;grid-template-columns:repeat(3,minmax(0,1fr));gap:8px}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(260px,1fr));gap:10px}
figure{margin:0}figure img{width:100%;border:1px solid var(--line);border-radius:6px}
figcaption{color:var(--muted);font-size:12px}
.settings .setting{display:inline-block;margin:2px 8px 2px 0;padding:1px 6px;background:#f2f4f7;
border-radius:4px;font-size:12px}.settings .k{color:var(--muted)}
footer{color:var(--muted);font-size:12px;max-width:1220px;margin:0 auto;padding:0 24px 30px}
@media (max-width:900px){.cards{grid-template-columns:repeat(2,1fr)}.two{grid-template-columns:1fr}
.plots{grid-template-columns:1fr}}
@media print{details.group{display:block}body{background:#fff}}
"""

JS = """
(function(){
function val(c){var v=c.getAttribute('data-v');if(v===null)v=c.textContent;var n=parseFloat(v);
return {s:v,n:(v!==''&&isFinite(n))?n:null};}
function sortBy(th,desc){var t=th.closest('table'),b=t.tBodies[0],i=th.cellIndex;
var rows=[].slice.call(b.rows);rows.sort(function(r1,r2){var a=val(r1.cells[i]),c=val(r2.cells[i]);
if(a.n===null&&c.n===null)return desc?c.s.localeCompare(a.s):a.s.localeCompare(c.s);
if(a.n===null)return 1;if(c.n===null)return -1;return desc?c.n-a.n:a.n-c.n;});
rows.forEach(function(r){b.appendChild(r);});
[].forEach.call(th.parentNode.cells,function(h){h.removeAttribute('aria-sort');});
th.setAttribute('aria-sort',desc?'descending':'ascending');}
[].forEach.call(document.querySelectorAll('table.sortable th'),function(th){
th.addEventListener('click',function(){sortBy(th,th.getAttribute('aria-sort')==='ascending');});});
var m=/sort=([a-z]+)-(asc|desc)/.exec(location.hash||'');
if(m){var th=document.querySelector('#bone-table th[data-key="'+m[1]+'"]');if(th)sortBy(th,m[2]==='desc');}
document.documentElement.setAttribute('data-js','ready');
})();
"""


def guarded(fn, *args) -> str:
    """``fn(*args)``, or a notice in its place when it raises (one broken part loses no more)."""
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001  (any failure of one section)
        return (f'<section class="section-error"><p class="notice bad">This part of the report '
                f'could not be drawn: {esc(type(exc).__name__)}: {esc(exc)}</p></section>')


def page_link(path: Path, out_dir: Path) -> str:
    """``path`` as linked from a page in ``out_dir``: relative (POSIX), a file URI on another drive."""
    try:
        return Path(os.path.relpath(path.resolve(), out_dir.resolve())).as_posix()
    except ValueError:  # another drive on Windows
        return path.resolve().as_uri()


def document(title: str, subtitle: str, parts, css: str = CSS, tail: str = None) -> str:
    """The whole page: header (``title``, ``subtitle``), ``parts`` (HTML strings) in ``<main>``,
    then ``tail`` (default the footer and the sort script), styled by ``css``."""
    tail = f"{FOOTER}<script>{JS}</script>" if tail is None else tail
    return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8" />'
            '<meta name="viewport" content="width=device-width, initial-scale=1" />'
            f'<title>{esc(title)}</title><style>{css}</style></head><body>'
            f'<header><h1>{esc(title)}</h1><p>{esc(subtitle)}</p></header><main>'
            + "".join(parts) + f'</main>{tail}</body></html>\n')

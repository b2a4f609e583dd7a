"""report
======

``write_report``: one browsable page of a batch run's output folder, ``OUT_DIR/report.html``, that works offline
from the folder (no CDN, no server: open the file).

What it reads: every ``summary.json`` under the folder (one per subcommand and output folder: ``synth``, ``sample``,
``export``, ``render``, ``eval``, ...; with the items of earlier runs into the same folder that the last one did
not redo, ``earlier_items``), and the files those summaries name as outputs: grasp files
(``*.grasps.json``: count and per-grasp metric means), evaluation files (``*.eval.json``: metric means), previews
(``*.png``, shown at 200 px) and GLB files (the 3D view: one button per GLB of the asset, a grasp's own file
each when the export was rigged; animated GLBs play). Items are grouped by asset: the stem of their input
("mug.obj", "mug.grasps.json" and "mug.hand_000.ply" are all "mug").

What it writes: ``report.html`` (the table, with failures and their one-line reasons at the top, sortable by any
column; the previews linked by relative paths) and ``report_files/``: the 3D viewer (Google's ``<model-viewer>``,
Apache-2.0, bundled in graspkit from the npm registry, with three.js inside it, MIT) and each GLB wrapped as a
script (``report_files/glb/N.js``). Why wrapped: a page opened from ``file://`` may load scripts from its folder but
may not fetch files (browsers block it), so the viewer gets the bytes from a script, loaded when a row's 3D view is
opened (or for ``report.html#view=ASSET``).
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from graspkit.errors import InputError
from graspkit.geometry.meshio import write_bytes_atomic

#: The bundled viewer (``graspkit/assets/viewer``, see its README).
VIEWER_JS = "model-viewer-umd.min.js"
#: Status order, worst first: an asset's status is its worst stage's.
STATUS_ORDER = ("failed", "interrupted", "skipped", "ok")


@dataclass
class AssetRow:
    """One asset of the run: its stages' outcomes and what they wrote."""

    name: str
    #: stage (subcommand) -> {"status", "message", "seconds"} of its summary item
    stages: dict = field(default_factory=dict)
    previews: list[Path] = field(default_factory=list)
    glbs: list[Path] = field(default_factory=list)
    #: metric -> value: grasp counts and means of per-grasp metrics, evaluation means
    metrics: dict = field(default_factory=dict)
    #: stage -> the summary.json it was read from
    sources: dict = field(default_factory=dict)

    @property
    def status(self) -> str:
        states = [s["status"] for s in self.stages.values()] or ["ok"]
        return min(states, key=lambda s: STATUS_ORDER.index(s) if s in STATUS_ORDER else 0)

    @property
    def reasons(self) -> list[str]:
        return [f"{stage}: {s['message']}" for stage, s in self.stages.items() if s["status"] == "failed" and s.get("message")]

    @property
    def seconds(self) -> float:
        return float(sum(s.get("seconds") or 0.0 for s in self.stages.values()))


def _asset_name(path: str) -> str:
    """'dir/mug.grasps.json' -> 'mug', 'mug.hand_000.ply' -> 'mug', 'mug.obj' -> 'mug'."""
    return Path(path).name.split(".")[0]


def _mean_metrics(rows: list[dict], prefix: str = "") -> dict:
    """Means of the numeric (and boolean, as %) entries of per-grasp metric dicts."""
    keys = sorted({k for r in rows for k, v in r.items() if isinstance(v, (int, float, bool))})
    out = {}
    for k in keys:
        vals = [float(r[k]) for r in rows if isinstance(r.get(k), (int, float, bool)) and r.get(k) == r.get(k)]
        if vals:
            boolean = all(isinstance(r.get(k), bool) for r in rows if k in r)
            out[prefix + (f"{k} %" if boolean else k)] = sum(vals) / len(vals) * (100.0 if boolean else 1.0)
    return out


def _read_outputs(row: AssetRow, outputs: list[Path]) -> None:
    for out in outputs:
        name = out.name.lower()
        if not out.is_file() or out in row.previews or out in row.glbs:
            continue
        if name.endswith(".png"):
            row.previews.append(out)
        elif name.endswith(".glb"):
            row.glbs.append(out)
        elif name.endswith(".grasps.json"):
            try:
                rec = json.loads(out.read_text())
            except (OSError, ValueError):
                continue
            grasps = rec.get("grasps", [])
            row.metrics["grasps"] = len(grasps)
            row.metrics.update(_mean_metrics([g.get("metrics", {}) for g in grasps], "grasp "))
        elif name.endswith(".eval.json"):
            try:
                rec = json.loads(out.read_text())
            except (OSError, ValueError):
                continue
            row.metrics.update(_mean_metrics(rec.get("records", []), "eval "))


def collect(out_dir: str | os.PathLike) -> list[AssetRow]:
    """The assets of every ``summary.json`` under ``out_dir``, failures first, then by name."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise InputError(f"{out_dir}: not a folder; give the output folder of a graspkit run")
    summaries = sorted(p for p in out_dir.rglob("summary.json") if "report_files" not in p.parts)
    if not summaries:
        raise InputError(f"{out_dir}: no summary.json under it; give the output folder of a graspkit run (graspkit synth/sample/export ... -o DIR)")
    rows: dict[str, AssetRow] = {}
    for path in summaries:
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable graspkit summary ({exc}); rerun the command that wrote it") from None
        stage = str(summary.get("command", path.parent.name))
        for item in [*summary.get("earlier_items", []), *summary.get("items", [])]:  # newer last
            name = _asset_name(str(item.get("input", "")))
            row = rows.setdefault(name, AssetRow(name))
            key = stage if row.sources.get(stage, path) == path else f"{stage} ({path.parent.name})"
            if key in row.stages and item.get("status") == "skipped":
                continue  # skipped because an earlier run wrote it: that run's record stands
            row.sources[key] = path
            row.stages[key] = {"status": item.get("status", "ok"), "message": item.get("message", ""), "seconds": item.get("seconds")}
            for k, v in (item.get("metrics") or {}).items():  # the summary's per-file metrics, named by their stage
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    row.metrics[f"{key} {k}"] = v
            # an output as recorded (absolute, or relative to where the command ran), else beside the summary (the
            # folder was moved, or the report runs from elsewhere)
            outs = [Path(o) for o in item.get("outputs", [])]
            _read_outputs(row, [o if o.exists() else path.parent / o.name for o in outs])
    return sorted(rows.values(), key=lambda r: (STATUS_ORDER.index(r.status) if r.status in STATUS_ORDER else 0, r.name))


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return html.escape(str(v))


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>graspkit report: {title}</title>
<style>
body {{ font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }}
h1 {{ font-size: 1.4em; margin: 0 0 .3em; }}
.meta {{ color: #666; margin-bottom: 1em; }}
.failures {{ background: #fdecea; border: 1px solid #f5c2c0; padding: .6em 1em; margin-bottom: 1em; }}
.failures li {{ font-family: ui-monospace, monospace; font-size: 12px; }}
table {{ border-collapse: collapse; }}
th, td {{ border-bottom: 1px solid #ddd; padding: 4px 8px; text-align: left; vertical-align: middle; }}
th {{ cursor: pointer; background: #f4f4f4; position: sticky; top: 0; user-select: none; }}
th.sorted-asc::after {{ content: " \\25B2"; }} th.sorted-desc::after {{ content: " \\25BC"; }}
td.num {{ text-align: right; font-variant-numeric: tabular-nums; }}
.status-failed {{ color: #b00020; font-weight: bold; }} .status-ok {{ color: #1b7f3b; }} .status-skipped {{ color: #777; }}
img.thumb {{ height: 200px; width: auto; max-width: 640px; }}
table.m td {{ border: 0; padding: 0 6px 0 0; font-size: 12px; }} table.m td.num {{ text-align: right; }}
#viewer nav button.on {{ font-weight: bold; }}
button.view {{ cursor: pointer; }}
#viewer {{ position: fixed; right: 0; top: 0; width: 48vw; height: 100vh; background: #fafafa; border-left: 1px solid #ccc;
           display: none; box-shadow: -4px 0 12px rgba(0,0,0,.1); }}
#viewer.open {{ display: block; }}
#viewer model-viewer {{ width: 100%; height: calc(100% - 2.5em); background: #eef1f4; }}
#viewer header {{ height: 2.5em; display: flex; align-items: center; justify-content: space-between; padding: 0 1em; }}
</style>
<script src="report_files/{viewer}"></script>
</head><body>
<h1>graspkit report</h1>
<div class="meta">{meta}</div>
{failures}
<div class="meta">sort by metric (largest first): <select onchange="sortByMetric(this.value)"><option value=""></option>{metric_options}</select></div>
<table id="assets"><thead><tr>{head}</tr></thead><tbody>
{rows}
</tbody></table>
<div id="viewer"><header><b id="viewer-title"></b><nav id="viewer-grasps"></nav><button onclick="closeViewer()">close</button></header>
<model-viewer id="mv" camera-controls auto-rotate autoplay shadow-intensity="0.6" exposure="1.0" interaction-prompt="none"></model-viewer></div>
<script>
const GLB = {glb_map};
window.__graspkitGlb = window.__graspkitGlb || {{}};
function glbUrl(b64) {{
  const bin = atob(b64); const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return URL.createObjectURL(new Blob([bytes], {{type: "model/gltf-binary"}}));
}}
function showGrasp(name, k) {{
  const files = window.__graspkitGlb[name];
  document.getElementById("mv").src = glbUrl(files[k].data);
  document.querySelectorAll("#viewer-grasps button").forEach((b, i) => b.classList.toggle("on", i === k));
}}
function openViewer(name, k) {{
  const file = GLB[name]; if (!file) return;
  const show = () => {{
    document.getElementById("viewer-title").textContent = name;
    const nav = document.getElementById("viewer-grasps"); nav.innerHTML = "";
    const files = window.__graspkitGlb[name];
    if (files.length > 1) files.forEach((f, i) => {{
      const b = document.createElement("button"); b.textContent = f.label; b.onclick = () => showGrasp(name, i); nav.appendChild(b);
    }});
    showGrasp(name, Math.min(k || 0, files.length - 1));
    document.getElementById("viewer").classList.add("open");
  }};
  if (window.__graspkitGlb[name]) return show();
  const s = document.createElement("script"); s.src = file; s.onload = show; document.head.appendChild(s);
}}
function closeViewer() {{ document.getElementById("viewer").classList.remove("open"); }}
function sortBy(th, col) {{
  const tbody = document.querySelector("#assets tbody");
  const asc = !th.classList.contains("sorted-asc");
  document.querySelectorAll("#assets th").forEach(h => h.classList.remove("sorted-asc", "sorted-desc"));
  th.classList.add(asc ? "sorted-asc" : "sorted-desc");
  const key = tr => tr.children[col].dataset.sort ?? tr.children[col].textContent;
  const rows = Array.from(tbody.rows).sort((a, b) => {{
    const x = key(a), y = key(b), nx = parseFloat(x), ny = parseFloat(y);
    const c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : String(x).localeCompare(String(y));
    return asc ? c : -c;
  }});
  rows.forEach(r => tbody.appendChild(r));
}}
document.querySelectorAll("#assets th").forEach((th, i) => th.addEventListener("click", () => sortBy(th, i)));
function sortByMetric(key) {{
  if (!key) return;
  const tbody = document.querySelector("#assets tbody");
  const val = tr => {{ const c = tr.querySelector(`td[data-key="${{CSS.escape(key)}}"]`); return c ? parseFloat(c.dataset.sort) : -Infinity; }};
  Array.from(tbody.rows).sort((a, b) => val(b) - val(a)).forEach(r => tbody.appendChild(r));
}}
addEventListener("load", () => {{ document.documentElement.dataset.scrollWidth = document.documentElement.scrollWidth; }});
const m = location.hash.match(/^#view=([^&]+)(?:&grasp=(\\d+))?$/); if (m) openViewer(decodeURIComponent(m[1]), parseInt(m[2] || "0"));
</script>
</body></html>
"""


def _glb_label(path: Path) -> str:
    """The 3D view's button of one GLB: "grasp 1" for ``NAME.grasp_000.rig.glb``, else the file's name."""
    import re

    m = re.search(r"\.grasp_(\d+)\.", path.name)
    return f"grasp {int(m.group(1)) + 1}" if m else path.name


def write_report(out_dir: str | os.PathLike, title: str | None = None) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/report_files/`` (see the module docstring); returns the page."""
    out_dir = Path(out_dir)
    rows = collect(out_dir)
    files = out_dir / "report_files"
    (files / "glb").mkdir(parents=True, exist_ok=True)
    for old in (files / "glb").glob("*.js"):  # the page's own scripts of an earlier report: rewritten below
        old.unlink()
    src = Path(__file__).resolve().parent.parent / "assets" / "viewer" / VIEWER_JS
    if not src.is_file():
        raise InputError(f"{src}: the bundled 3D viewer is missing; reinstall graspkit")
    dst = files / VIEWER_JS
    if not dst.is_file() or dst.stat().st_size != src.stat().st_size:
        shutil.copyfile(src, dst)
    metric_keys = sorted({k for r in rows for k in r.metrics})
    stages = sorted({s for r in rows for s in r.stages})
    head = ["asset", "status", "preview", "3D", *stages, "s", "metrics"]
    glb_map, body = {}, []
    for i, r in enumerate(rows):
        rank = STATUS_ORDER.index(r.status) if r.status in STATUS_ORDER else 0
        cells = [f"<td>{html.escape(r.name)}</td>", f'<td class="status-{r.status}" data-sort="{rank}">{r.status}</td>']
        thumbs = "".join(f'<a href="{html.escape(_rel(p, out_dir))}"><img class="thumb" src="{html.escape(_rel(p, out_dir))}" alt="{html.escape(r.name)}"></a>'
                         for p in r.previews[:1])
        cells.append(f"<td>{thumbs}</td>")
        if r.glbs:
            js = files / "glb" / f"{i}.js"
            payload = [{"label": _glb_label(p), "data": base64.b64encode(p.read_bytes()).decode("ascii")} for p in sorted(r.glbs)]
            script = f"window.__graspkitGlb = window.__graspkitGlb || {{}};\nwindow.__graspkitGlb[{json.dumps(r.name)}] = {json.dumps(payload)};\n"
            write_bytes_atomic(js, script.encode())
            glb_map[r.name] = _rel(js, out_dir)
            cells.append(f'<td><button class="view" onclick=\'openViewer({html.escape(json.dumps(r.name), quote=True)})\'>3D</button></td>')
        else:
            cells.append("<td></td>")
        for s in stages:
            st = r.stages.get(s)
            tip = html.escape(st["message"] if st else "", quote=True)
            cells.append(f'<td class="status-{st["status"] if st else ""}" title="{tip}">{st["status"] if st else ""}</td>')
        cells.append(f'<td class="num">{r.seconds:.1f}</td>')
        # the metrics in one cell (a small table): a row stays narrow however many metrics the run has
        mrows = "".join(f'<tr><td>{html.escape(k)}</td><td class="num" data-key="{html.escape(k, quote=True)}" data-sort="{r.metrics[k]}">'
                        f'{_fmt(r.metrics[k])}</td></tr>' for k in metric_keys if k in r.metrics)
        cells.append(f'<td><table class="m">{mrows}</table></td>')
        body.append(f'<tr data-asset="{html.escape(r.name, quote=True)}">' + "".join(cells) + "</tr>")
    failed = [r for r in rows if r.status == "failed"]
    failures = ""
    if failed:
        items = "".join(f"<li>{html.escape(r.name)}: {html.escape('; '.join(r.reasons) or 'failed')}</li>" for r in failed)
        failures = f'<div class="failures"><b>{len(failed)} failed</b><ul>{items}</ul></div>'
    counts = {s: sum(r.status == s for r in rows) for s in STATUS_ORDER}
    meta = f"{html.escape(str(out_dir.resolve()))}: {len(rows)} assets, " + ", ".join(f"{n} {s}" for s, n in counts.items() if n) + \
           f"; stages: {html.escape(', '.join(stages))}"
    page = PAGE.format(title=html.escape(title or out_dir.name), viewer=VIEWER_JS, meta=meta, failures=failures,
                       head="".join(f"<th>{html.escape(h)}</th>" for h in head), rows="\n".join(body), glb_map=json.dumps(glb_map),
                       metric_options="".join(f'<option value="{html.escape(k, quote=True)}">{html.escape(k)}</option>' for k in metric_keys))
    return write_bytes_atomic(out_dir / "report.html", page.encode("utf-8"))

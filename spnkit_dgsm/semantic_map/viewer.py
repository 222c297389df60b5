"""``index.html``: a self-contained interactive viewer of a semantic map.

One file, no network access: the map image is embedded as a PNG data URI, the places
as JSON, the JavaScript inline. Hover or click a place (an SVG circle of class
``place``) to see its polar grid, its class posterior, its log P(x) against the
training distribution, and the model's completion of the grid with one view masked
(the user picks the view; completions are precomputed, see :class:`MapOptions`).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..data.grid import RING_EDGES
from .core import SemanticMap
from .export import summary
from .render import class_color, crop_box, image_frame, map_rgb

__all__ = ["viewer_data", "write_html", "write_index"]


def _png_data_uri(rgb: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb, "RGB").save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _digits(a: np.ndarray) -> str:
    return "".join("012"[int(v)] for v in np.asarray(a).ravel())


def _histogram(train: np.ndarray, places: np.ndarray, bins: int = 40) -> dict[str, list]:
    lo = float(np.quantile(train, 0.002))
    lo = min(lo, float(np.quantile(places, 0.02)))
    hi = max(float(train.max()), float(places.max()))
    counts, edges = np.histogram(np.clip(train, lo, hi), bins=bins, range=(lo, hi))
    return {"counts": counts.tolist(), "edges": [round(float(e), 3) for e in edges]}


def _marker_radius(u: np.ndarray, v: np.ndarray) -> float:
    """Markers of 0.55 x the median distance to the nearest other place (0.05 to 0.25 m)."""
    if len(u) < 2:
        return 0.2
    from scipy.spatial import cKDTree

    d, _ = cKDTree(np.column_stack([u, v])).query(np.column_stack([u, v]), k=2)
    return round(float(np.clip(0.55 * np.median(d[:, 1]), 0.05, 0.25)), 3)


def viewer_data(smap: SemanticMap) -> dict[str, Any]:
    """Everything the page shows, as plain JSON values."""
    from ..report import to_jsonable

    inp = smap.input
    u, v = image_frame(inp.grid, inp.x, inp.y)
    rgb, ext = map_rgb(inp.grid, crop_box(inp.grid, u, v))
    def r3(a):
        return np.round(np.asarray(a, dtype=float), 3).tolist()

    comp = {str(int(i)): [_digits(c) for c in smap.completion[m]]
            for m, i in enumerate(smap.completion_index)}
    cls_index = {c: k for k, c in enumerate(smap.classes)}
    return to_jsonable({
        "name": inp.name, "classes": smap.classes,
        "colors": [class_color(c) for c in smap.classes],
        "threshold": round(smap.threshold, 3), "quantile": smap.options.novelty_quantile,
        "smooth": int(smap.options.smooth), "views": int(smap.options.views),
        "radius": _marker_radius(u, v),
        "ring_edges": r3(RING_EDGES), "hist": _histogram(smap.train_log_likelihood, smap.log_px),
        "train_n": int(smap.train_log_likelihood.size),
        "train_sorted": r3(np.sort(smap.train_log_likelihood)[:: max(1, smap.train_log_likelihood.size // 400)]),
        "image": {"href": _png_data_uri(rgb), "ext": r3(ext)},
        "places": {
            "u": r3(u), "v": r3(v), "x": r3(inp.x), "y": r3(inp.y),
            "pred": [cls_index[c] for c in smap.predicted], "conf": r3(smap.confidence),
            "p": [r3(p) for p in smap.proba],
            "ps": None if smap.smoothed is None else [r3(p) for p in smap.smoothed],
            "lp": r3(smap.log_px), "novel": smap.novel.tolist(),
            "truth": inp.label.tolist(), "grid": [_digits(g) for g in inp.polar],
        },
        "completion": comp, "n_completion": len(comp),
        "summary": summary(smap),
    })


_STYLE = """
body{font-family:system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header{padding:8px 16px;background:#263238;color:#fff}
header h1{font-size:18px;margin:0}header p{margin:2px 0;font-size:13px;color:#cfd8dc}
main{display:flex;gap:12px;padding:12px;align-items:flex-start}
#mapbox{flex:1 1 auto;min-width:300px;background:#fff;border:1px solid #ccc}
#map{width:100%;height:auto;display:block;cursor:crosshair}
.place{stroke:none}.place.novel{stroke:#000;stroke-width:var(--novel)}
.place:hover,.place.selected{stroke:#e91e63;stroke-width:var(--sel);stroke-opacity:1}
#side{flex:0 0 380px}#legend span{display:inline-block;margin:0 8px 4px 0;font-size:13px}
#legend i{display:inline-block;width:11px;height:11px;margin-right:4px;vertical-align:-1px}
#panel{background:#fff;border:1px solid #ccc;padding:8px 12px;font-size:13px}
#panel h2{font-size:16px;margin:4px 0}.bar{display:flex;align-items:center;margin:2px 0}
.bar .lab{width:110px}.bar .track{flex:1;background:#eee;height:12px;position:relative}
.bar .fill{height:12px}.bar .sm{position:absolute;left:0;bottom:0;height:3px;background:#000}
.bar .val{width:52px;text-align:right}.views button{margin:1px;font-size:11px;padding:2px 4px}
.views button.on{background:#263238;color:#fff}canvas{display:block}
.row{display:flex;gap:8px}.muted{color:#666}#hint{font-size:13px;color:#555;margin:6px 0}
"""

_SCRIPT = r"""
(function(){
'use strict';
const D = JSON.parse(document.getElementById('data').textContent);
const P = D.places, N = P.u.length, NS = 'http://www.w3.org/2000/svg';
const STATE = ['#c8c8c8', '#ffffff', '#1e1e1e'];
const [u0, u1, v0, v1] = D.image.ext;
const svg = document.getElementById('map');
svg.setAttribute('viewBox', [u0, -v1, u1 - u0, v1 - v0].join(' '));
const img = document.createElementNS(NS, 'image');
img.setAttribute('href', D.image.href);
img.setAttribute('x', u0); img.setAttribute('y', -v1);
img.setAttribute('width', u1 - u0); img.setAttribute('height', v1 - v0);
img.setAttribute('preserveAspectRatio', 'none');
img.setAttribute('style', 'image-rendering:pixelated');
svg.appendChild(img);
const radius = D.radius;
svg.style.setProperty('--novel', (0.3 * radius).toFixed(3));
svg.style.setProperty('--sel', (0.6 * radius).toFixed(3));
let pinned = -1;
for (let i = 0; i < N; i++) {
  const c = document.createElementNS(NS, 'circle');
  c.setAttribute('cx', P.u[i]); c.setAttribute('cy', -P.v[i]); c.setAttribute('r', radius);
  c.setAttribute('fill', D.colors[P.pred[i]]);
  c.setAttribute('fill-opacity', Math.max(0.15, P.conf[i]));
  c.setAttribute('class', 'place' + (P.novel[i] ? ' novel' : ''));
  c.dataset.index = i;
  const t = document.createElementNS(NS, 'title');
  t.textContent = '#' + i + ' ' + D.classes[P.pred[i]] + ' ' + (100 * P.conf[i]).toFixed(0) + '%';
  c.appendChild(t);
  c.addEventListener('mouseenter', () => show(i));
  c.addEventListener('mouseleave', () => { if (pinned >= 0) show(pinned); });
  c.addEventListener('click', (e) => { e.stopPropagation(); pin(i); });
  svg.appendChild(c);
}
const legend = document.getElementById('legend');
D.classes.forEach((c, k) => {
  const s = document.createElement('span');
  s.innerHTML = '<i style="background:' + D.colors[k] + '"></i>' + c.replace(/_/g, ' ');
  legend.appendChild(s);
});
const ln = document.createElement('span');
ln.innerHTML = '<i style="border:2px solid #000;border-radius:50%;width:8px;height:8px"></i>novel (log P(x) &lt; ' + D.threshold.toFixed(1) + ')';
legend.appendChild(ln);
let view = 0;
const views = document.getElementById('views');
for (let k = 0; k < D.views; k++) {
  const b = document.createElement('button');
  const a0 = -180 + k * 360 / D.views, a1 = a0 + 360 / D.views;
  b.textContent = a0.toFixed(0) + '\u00b0..' + a1.toFixed(0) + '\u00b0';
  b.dataset.view = k;
  b.addEventListener('click', () => { view = k; if (current >= 0) show(current); });
  views.appendChild(b);
}
let current = -1;
function pin(i) {
  if (pinned >= 0) svg.querySelector('circle[data-index="' + pinned + '"]').classList.remove('selected');
  pinned = i;
  svg.querySelector('circle[data-index="' + i + '"]').classList.add('selected');
  show(i);
}
function drawPolar(canvas, grid, maskView) {
  const ctx = canvas.getContext('2d'), W = canvas.width, cx = W / 2, cy = W / 2;
  const R = D.ring_edges, scale = (W / 2 - 14) / R[R.length - 1];
  const nA = grid.length / (R.length - 1);
  ctx.clearRect(0, 0, W, W);
  for (let r = 0; r < R.length - 1; r++) {
    for (let j = 0; j < nA; j++) {
      const a0 = (-180 + j * 360 / nA) * Math.PI / 180, a1 = (-180 + (j + 1) * 360 / nA) * Math.PI / 180;
      ctx.beginPath();
      ctx.arc(cx, cy, R[r + 1] * scale, -a0, -a1, true);
      ctx.arc(cx, cy, R[r] * scale, -a1, -a0, false);
      ctx.closePath();
      ctx.fillStyle = STATE[+grid[r * nA + j]];
      ctx.fill();
    }
  }
  ctx.strokeStyle = '#999'; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.arc(cx, cy, R[R.length - 1] * scale, 0, 2 * Math.PI); ctx.stroke();
  ctx.fillStyle = '#e91e63'; ctx.beginPath(); ctx.arc(cx, cy, 3, 0, 2 * Math.PI); ctx.fill();
  if (maskView !== undefined) {
    const w = 360 / D.views, a0 = (-180 + maskView * w) * Math.PI / 180, a1 = a0 + w * Math.PI / 180;
    ctx.strokeStyle = '#e53935'; ctx.lineWidth = 2; ctx.beginPath();
    ctx.arc(cx, cy, R[R.length - 1] * scale, -a0, -a1, true);
    ctx.arc(cx, cy, R[0] * scale, -a1, -a0, false); ctx.closePath(); ctx.stroke();
  }
  ctx.fillStyle = '#555'; ctx.font = '11px sans-serif';
  ctx.fillText('N', cx - 4, 11); ctx.fillText('E', W - 10, cy + 4);
}
function bars(el, p, ps) {
  el.innerHTML = '';
  D.classes.forEach((c, k) => {
    const row = document.createElement('div'); row.className = 'bar';
    row.innerHTML = '<span class="lab">' + c.replace(/_/g, ' ') + '</span><span class="track"><span class="fill" style="display:block;width:'
      + (100 * p[k]).toFixed(1) + '%;background:' + D.colors[k] + '"></span>'
      + (ps ? '<span class="sm" style="width:' + (100 * ps[k]).toFixed(1) + '%"></span>' : '')
      + '</span><span class="val">' + (100 * p[k]).toFixed(1) + '%</span>';
    el.appendChild(row);
  });
}
function hist(el, lp) {
  const H = D.hist, W = 356, Hh = 90, n = H.counts.length, lo = H.edges[0], hi = H.edges[n];
  const mx = Math.max(...H.counts), x = (v) => 4 + (W - 8) * (Math.min(Math.max(v, lo), hi) - lo) / (hi - lo);
  let s = '<svg xmlns="' + NS + '" width="' + W + '" height="' + (Hh + 18) + '">';
  H.counts.forEach((c, k) => {
    const h = mx ? (Hh - 4) * c / mx : 0;
    s += '<rect x="' + x(H.edges[k]) + '" y="' + (Hh - h) + '" width="' + Math.max(0.5, x(H.edges[k + 1]) - x(H.edges[k]) - 0.5) + '" height="' + h + '" fill="#90a4ae"/>';
  });
  s += '<line x1="' + x(D.threshold) + '" x2="' + x(D.threshold) + '" y1="0" y2="' + Hh + '" stroke="#000" stroke-dasharray="3,2"/>';
  s += '<line x1="' + x(lp) + '" x2="' + x(lp) + '" y1="0" y2="' + Hh + '" stroke="#e91e63" stroke-width="2"/>';
  s += '<text x="4" y="' + (Hh + 14) + '" font-size="10">' + lo.toFixed(0) + '</text><text x="' + (W - 30) + '" y="' + (Hh + 14) + '" font-size="10">' + hi.toFixed(0) + '</text></svg>';
  const below = D.train_sorted.filter((v) => v < lp).length / D.train_sorted.length;
  el.innerHTML = s + '<div>log P(x) = <b>' + lp.toFixed(1) + '</b> (pink); training places (grey, n = ' + D.train_n
    + '): ' + (100 * below).toFixed(0) + '% lower; novelty threshold ' + D.threshold.toFixed(1) + ' (dashed, '
    + (100 * D.quantile).toFixed(0) + '% quantile)</div>';
}
function show(i) {
  current = i;
  const panel = document.getElementById('panel');
  panel.hidden = false;
  document.getElementById('hint').hidden = true;
  const pred = D.classes[P.pred[i]], truth = P.truth[i];
  document.getElementById('ptitle').textContent = 'Place #' + i + ': ' + pred.replace(/_/g, ' ');
  document.getElementById('pinfo').innerHTML = 'x = ' + P.x[i].toFixed(2) + ' m, y = ' + P.y[i].toFixed(2)
    + ' m; P(' + pred + ' | x) = ' + (100 * P.conf[i]).toFixed(1) + '%'
    + (D.smooth > 1 ? ' (smoothed over ' + D.smooth + ' poses)' : '')
    + (P.novel[i] ? '; <b>novel</b>' : '') + (truth ? '; true label: <b>' + truth + '</b>' : '');
  drawPolar(document.getElementById('grid'), P.grid[i]);
  bars(document.getElementById('bars'), P.p[i], P.ps ? P.ps[i] : null);
  hist(document.getElementById('hist'), P.lp[i]);
  views.querySelectorAll('button').forEach((b) => b.classList.toggle('on', +b.dataset.view === view));
  const comp = D.completion[String(i)], info = document.getElementById('cinfo'), cv = document.getElementById('completion');
  if (!comp) {
    cv.hidden = true;
    info.textContent = 'No completion precomputed for this place (' + D.n_completion + ' of ' + N + ' places have them, evenly spread).';
    return;
  }
  cv.hidden = false;
  const nA = P.grid[i].length / (D.ring_edges.length - 1), w = nA / D.views, g = P.grid[i].split('');
  let same = 0;
  for (let r = 0; r < D.ring_edges.length - 1; r++) for (let j = 0; j < w; j++) {
    const k = r * nA + view * w + j, val = comp[view][r * w + j];
    if (g[k] === val) same++;
    g[k] = val;
  }
  drawPolar(cv, g.join(''), view);
  info.textContent = 'View ' + view + ' masked (red) and filled by the model (MPE): ' + same + ' of '
    + (w * (D.ring_edges.length - 1)) + ' cells equal the observed grid.';
}
// zoom with the wheel (around the pointer), pan by dragging, double-click resets
const home = [u0, -v1, u1 - u0, v1 - v0];
let vb = home.slice(), drag = null;
function setView(b) { vb = b; svg.setAttribute('viewBox', b.join(' ')); }
function toMap(e) {
  const r = svg.getBoundingClientRect();
  return [vb[0] + (e.clientX - r.left) / r.width * vb[2], vb[1] + (e.clientY - r.top) / r.height * vb[3]];
}
svg.addEventListener('wheel', (e) => {
  e.preventDefault();
  const f = Math.exp(0.0015 * e.deltaY), [mx, my] = toMap(e);
  const w = Math.min(home[2], Math.max(1, vb[2] * f)), h = w * home[3] / home[2];
  setView([mx - (mx - vb[0]) * w / vb[2], my - (my - vb[1]) * h / vb[3], w, h]);
}, {passive: false});
svg.addEventListener('mousedown', (e) => { drag = {x: e.clientX, y: e.clientY, vb: vb.slice()}; });
window.addEventListener('mouseup', () => { drag = null; });
svg.addEventListener('mousemove', (e) => {
  if (!drag || !(e.buttons & 1)) return;
  const r = svg.getBoundingClientRect();
  setView([drag.vb[0] - (e.clientX - drag.x) / r.width * drag.vb[2],
           drag.vb[1] - (e.clientY - drag.y) / r.height * drag.vb[3], drag.vb[2], drag.vb[3]]);
});
svg.addEventListener('dblclick', () => setView(home.slice()));
window.semanticMap = {count: N, show: show, pin: pin};
})();
"""


def _header(smap: SemanticMap) -> str:
    ev = smap.evaluation()
    what = "poses" if smap.input.kind == "trajectory" else "places"
    lines = [f"{len(smap.input.x)} {what}; {int(smap.novel.sum())} flagged novel "
             + f"(log P(x) below {smap.threshold:.1f})"]
    if "rate" in ev:
        t = f"classification rate {100 * ev['rate']:.1f}% per pose"
        if "smoothed_rate" in ev:
            t += f", {100 * ev['smoothed_rate']:.1f}% smoothed over the last {smap.options.smooth} poses"
        lines.append(t + f" (mean per-class recall over {ev['n_known']} labelled places)")
    return "".join(f"<p>{html.escape(s)}</p>" for s in lines)


def write_html(smap: SemanticMap, path) -> Path:
    """Write the self-contained viewer page."""
    from .export import _text

    data = json.dumps(viewer_data(smap), separators=(",", ":")).replace("</", "<\\/")
    title = html.escape(f"Semantic map: {smap.input.name}")
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>{_STYLE}</style></head><body>
<header><h1>{title}</h1>{_header(smap)}</header>
<main><div id="mapbox"><svg id="map" xmlns="http://www.w3.org/2000/svg"></svg></div>
<div id="side"><div id="legend"></div>
<p id="hint">Hover over a place to inspect it; click to keep it. Wheel: zoom, drag: pan,
double-click: whole floor.</p>
<div id="panel" hidden><h2 id="ptitle"></h2><div id="pinfo"></div>
<div class="row"><div><b>polar grid</b> (north up, 5 m)<canvas id="grid" width="170" height="170"></canvas></div>
<div><b>completion</b><canvas id="completion" width="170" height="170"></canvas></div></div>
<div>mask view: <span id="views" class="views"></span></div><div id="cinfo" class="muted"></div>
<h3>P(class | x)</h3><div id="bars"></div>
<h3>log P(x) against training</h3><div id="hist"></div></div></div></main>
<script type="application/json" id="data">{data}</script>
<script>{_SCRIPT}</script></body></html>
"""
    return _text(Path(path), page)


def write_index(out_dir, floors: list[tuple[str, str]], title: str = "Semantic maps") -> Path:
    """A page linking the viewers of several floors: ``floors`` = [(name, sub-directory)]."""
    from .export import _text

    items = "".join(
        f"<li><a href='{html.escape(d)}/index.html'>{html.escape(n)}</a> "
        f"(<a href='{html.escape(d)}/semantic_map.png'>PNG</a>, "
        f"<a href='{html.escape(d)}/places.csv'>CSV</a>)</li>" for n, d in floors)
    page = (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>"
            f"{html.escape(title)}</title></head><body style='font-family:sans-serif'>"
            f"<h1>{html.escape(title)}</h1><ul>{items}</ul></body></html>")
    return _text(Path(out_dir) / "index.html", page)

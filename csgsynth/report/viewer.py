"""A self-contained HTML page with an interactive 3D view per model.

The viewer is a few dozen lines of JavaScript drawing on a 2D canvas (orthographic
projection, back-face culling, depth-sorted flat-shaded triangles, drag to rotate,
wheel to zoom). It needs no WebGL and loads nothing from the network, so the page
works offline, in headless browsers and in archived reports.
"""

from __future__ import annotations

import html
import json

import numpy as np

_SCRIPT = r"""
(function () {
  const models = JSON.parse(document.getElementById('csgsynth-data').textContent);
  function view(canvas, mesh, state) {
    const ctx = canvas.getContext('2d');
    const v = mesh.v, f = mesh.f;
    const n = v.length / 3;
    let cx = 0, cy = 0, cz = 0;
    for (let i = 0; i < n; i++) { cx += v[3*i]; cy += v[3*i+1]; cz += v[3*i+2]; }
    cx /= n; cy /= n; cz /= n;
    let r = 1e-9;
    for (let i = 0; i < n; i++) {
      r = Math.max(r, Math.hypot(v[3*i]-cx, v[3*i+1]-cy, v[3*i+2]-cz));
    }
    function draw() {
      const w = canvas.width, h = canvas.height;
      ctx.fillStyle = '#f4f4f4'; ctx.fillRect(0, 0, w, h);
      const cyw = Math.cos(state.yaw), syw = Math.sin(state.yaw);
      const cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
      const s = state.zoom * 0.45 * Math.min(w, h) / r;
      const p = new Float64Array(3 * n);
      for (let i = 0; i < n; i++) {
        const x = v[3*i]-cx, y = v[3*i+1]-cy, z = v[3*i+2]-cz;
        const x1 = cyw*x - syw*y, y1 = syw*x + cyw*y;        // yaw about z
        const y2 = cp*y1 - sp*z, z2 = sp*y1 + cp*z;          // pitch about x
        p[3*i] = w/2 + s*x1; p[3*i+1] = h/2 - s*z2; p[3*i+2] = y2;
      }
      const order = [];
      for (let t = 0; t < f.length / 3; t++) {
        const a = 3*f[3*t], b = 3*f[3*t+1], c = 3*f[3*t+2];
        const ux = p[b]-p[a], uy = p[b+1]-p[a+1], vx = p[c]-p[a], vy = p[c+1]-p[a+1];
        const area = ux*vy - uy*vx;
        if (area >= 0) continue;                               // back face (screen y points down)
        order.push([p[a+2] + p[b+2] + p[c+2], t]);
      }
      order.sort((A, B) => B[0] - A[0]);
      for (const [, t] of order) {
        const ia = f[3*t], ib = f[3*t+1], ic = f[3*t+2];
        // light from the viewer: shade by the world normal's component toward the camera
        const ax = v[3*ib]-v[3*ia], ay = v[3*ib+1]-v[3*ia+1], az = v[3*ib+2]-v[3*ia+2];
        const bx = v[3*ic]-v[3*ia], by = v[3*ic+1]-v[3*ia+1], bz = v[3*ic+2]-v[3*ia+2];
        let nx = ay*bz - az*by, ny = az*bx - ax*bz, nz = ax*by - ay*bx;
        const nl = Math.hypot(nx, ny, nz) || 1; nx /= nl; ny /= nl; nz /= nl;
        const vy1 = cp*(syw*nx + cyw*ny) - sp*nz;                 // the normal toward the camera
        const lit = 0.35 + 0.65 * Math.abs(vy1);
        const g = Math.round(60 + 170 * lit);
        ctx.fillStyle = mesh.color === 'b' ? `rgb(${g-40},${g-10},${Math.min(255,g+25)})` : `rgb(${Math.min(255,g+20)},${g-5},${g-45})`;
        ctx.strokeStyle = ctx.fillStyle;
        ctx.beginPath();
        ctx.moveTo(p[3*ia], p[3*ia+1]); ctx.lineTo(p[3*ib], p[3*ib+1]); ctx.lineTo(p[3*ic], p[3*ic+1]);
        ctx.closePath(); ctx.fill(); ctx.stroke();
      }
    }
    return draw;
  }
  for (const model of models) {
    const state = {yaw: 0.7, pitch: 0.45, zoom: 1.0};
    const draws = [];
    for (const mesh of model.meshes) {
      const canvas = document.getElementById(mesh.id);
      draws.push(view(canvas, mesh, state));
      let drag = null;
      canvas.addEventListener('mousedown', e => { drag = [e.clientX, e.clientY]; });
      window.addEventListener('mouseup', () => { drag = null; });
      canvas.addEventListener('mousemove', e => {
        if (!drag) return;
        state.yaw += 0.01 * (e.clientX - drag[0]); state.pitch += 0.01 * (e.clientY - drag[1]);
        drag = [e.clientX, e.clientY]; draws.forEach(d => d());
      });
      canvas.addEventListener('wheel', e => {
        e.preventDefault(); state.zoom *= Math.exp(-0.001 * e.deltaY); draws.forEach(d => d());
      }, {passive: false});
    }
    draws.forEach(d => d());
  }
})();
"""

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #eee; }
.model { margin: 1.2em 0; padding: 0.6em; border: 1px solid #ddd; }
.views { display: flex; gap: 1em; flex-wrap: wrap; }
.views figure { margin: 0; }
canvas { border: 1px solid #bbb; cursor: grab; }
pre { max-height: 16em; overflow: auto; background: #fafafa; font-size: 0.75em; padding: 0.5em; }
img { max-width: 48%; }
"""


def mesh_payload(mesh_id: str, vertices: np.ndarray, faces: np.ndarray, color: str, max_faces: int = 20000) -> dict:
    """JSON for one mesh: flat rounded vertex and face arrays (large meshes are thinned)."""
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces, int)
    if len(faces) > max_faces:  # keep the view responsive; every k-th face is enough to see the shape
        faces = faces[:: int(np.ceil(len(faces) / max_faces))]
    return {"id": mesh_id, "color": color, "v": np.round(vertices, 4).ravel().tolist(), "f": faces.ravel().tolist()}


def render_page(title: str, sections_html: str, models: list[dict]) -> str:
    """A complete HTML page.

    Parameters
    ----------
    title : str
    sections_html : str
        Tables and images (already HTML) shown above the model views.
    models : list of dict
        Each ``{"name", "caption", "meshes": [(label, vertices, faces)], "scad": str}``.
    """
    blocks, payload = [], []
    for i, model in enumerate(models):
        figures, meshes = [], []
        for j, (label, vertices, faces) in enumerate(model["meshes"]):
            mesh_id = f"view-{i}-{j}"
            meshes.append(mesh_payload(mesh_id, vertices, faces, "a" if j == 0 else "b"))
            figures.append(f'<figure><canvas id="{mesh_id}" width="360" height="300"></canvas>'
                           f"<figcaption>{html.escape(label)}</figcaption></figure>")
        payload.append({"name": model["name"], "meshes": meshes})
        scad = f"<details><summary>SCAD</summary><pre>{html.escape(model.get('scad', ''))}</pre></details>" if model.get("scad") else ""
        blocks.append(f'<div class="model"><h3>{html.escape(model["name"])}</h3>'
                      f'<p>{html.escape(model.get("caption", ""))}</p><div class="views">{"".join(figures)}</div>{scad}</div>')
    data = json.dumps(payload, separators=(",", ":")).replace("</", "<\\/")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>{html.escape(title)}</h1>{sections_html}<h2>Models</h2>{''.join(blocks)}"
        f'<script type="application/json" id="csgsynth-data">{data}</script>'
        f"<script>{_SCRIPT}</script></body></html>\n"
    )


__all__ = ["render_page", "mesh_payload"]

"""A saved walk in the browser: one self-contained HTML file (``fuzzyquad view RESULT``).

The page holds the run's frames (50 per second of simulated time by default) as JSON and
draws them on a canvas: the robot, the ground forces as arrows, the ZMP and the support
interval under it; a time slider, play/pause, a speed selector, and the current tracking
errors and voltages. No network access, no library: plain JavaScript.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from .._files import write_atomic
from ..model.kinematics import points
from ..params import robot_from_dict
from .animation import check_fps

__all__ = ["viewer_html", "write_viewer"]

_SCRIPT = r"""
const D = JSON.parse(document.getElementById('data').textContent);
const cv = document.getElementById('robot'), cx = cv.getContext('2d');
const slider = document.getElementById('slider'), play = document.getElementById('play');
const speed = document.getElementById('speed'), info = document.getElementById('info');
slider.max = D.t.length - 1;
const colors = ['#c33', '#3a3', '#d80', '#29a'];
let playing = false, last = null, pos = 0;
function draw(i) {
  const W = cv.width, H = cv.height, s = 260, x0 = D.com[i] - 1.8, y0 = H - 40;
  const X = x => (x - x0) * s, Y = y => y0 - y * s;
  cx.clearRect(0, 0, W, H);
  cx.strokeStyle = '#444'; cx.lineWidth = 1; cx.beginPath(); cx.moveTo(0, Y(0)); cx.lineTo(W, Y(0)); cx.stroke();
  const sup = D.support[i];
  if (sup[0] !== null) { cx.fillStyle = 'rgba(200,40,40,0.25)'; cx.fillRect(X(sup[0]), Y(0), X(sup[1]) - X(sup[0]), 10); }
  if (D.zmp[i] !== null) { cx.fillStyle = '#00f'; cx.beginPath(); cx.arc(X(D.zmp[i]), Y(0) + 5, 5, 0, 7); cx.fill(); }
  const p = D.points[i];
  cx.lineWidth = 6; cx.strokeStyle = D.failed && i === D.t.length - 1 ? '#f00' : '#63a';
  cx.beginPath(); cx.moveTo(X(p[0][0]), Y(p[0][1])); cx.lineTo(X(p[1][0]), Y(p[1][1])); cx.stroke();
  for (let m = 0; m < 4; m++) {
    const hip = m < 2 ? p[0] : p[1], knee = p[2 + m], foot = p[6 + m];
    cx.lineWidth = 4; cx.strokeStyle = D.failed && i === D.t.length - 1 ? '#f00' : colors[m];
    cx.beginPath(); cx.moveTo(X(hip[0]), Y(hip[1])); cx.lineTo(X(knee[0]), Y(knee[1])); cx.lineTo(X(foot[0]), Y(foot[1])); cx.stroke();
    const f = D.forces[i][m];
    if (D.stance[i][m] && f[0] !== null && f[1] !== null) {
      cx.lineWidth = 2; cx.strokeStyle = '#080';
      cx.beginPath(); cx.moveTo(X(foot[0]), Y(foot[1])); cx.lineTo(X(foot[0]) + f[0] * 0.25, Y(foot[1]) - f[1] * 0.25); cx.stroke();
    }
  }
  const err = D.err[i].map(e => (1000 * e).toFixed(3)).join(' '), v = D.v[i].map(x => x.toFixed(1)).join(' ');
  info.textContent = 't = ' + D.t[i].toFixed(3) + ' s   tracking errors (mrad): ' + err + '   voltages (V): ' + v;
  slider.value = i;
}
function frame(ts) {
  if (!playing) return;
  if (last !== null) pos += (ts - last) / 1000 * D.fps * parseFloat(speed.value);
  last = ts;
  if (pos >= D.t.length - 1) { pos = D.t.length - 1; playing = false; play.textContent = 'play'; }
  draw(Math.floor(pos));
  requestAnimationFrame(frame);
}
slider.addEventListener('input', () => { pos = parseInt(slider.value); draw(pos); });
play.addEventListener('click', () => {
  playing = !playing; play.textContent = playing ? 'pause' : 'play'; last = null;
  if (playing) { if (pos >= D.t.length - 1) pos = 0; requestAnimationFrame(frame); }
});
draw(0);
"""


def _frames(result, fps: float) -> dict:
    fps = check_fps(fps)
    robot = robot_from_dict(result.meta["plant"], source="result")
    dt = (
        float(np.median(np.diff(result.t)))
        if result.t.size > 1
        else result.meta.get("sample_time", 1e-3)
    )
    step = max(1, int(round(1.0 / (fps * dt))))
    idx = np.arange(0, result.t.size, step)
    if idx[-1] != result.t.size - 1:
        idx = np.append(idx, result.t.size - 1)
    pts = []
    for k in idx:
        p = points(robot, result.q[k])
        pts.append(
            [
                p["rear_hip"].tolist(),
                p["front_hip"].tolist(),
                *p["knee"].tolist(),
                *p["foot"].tolist(),
            ]
        )

    def clean(a, digits=5):
        # JSON has no NaN: a sample without a value (the last one's forces) is null
        return [None if not np.isfinite(x) else round(float(x), digits) for x in a]

    return {
        "t": [round(float(x), 4) for x in result.t[idx]],
        "points": pts,
        "forces": [[clean(foot, 2) for foot in row] for row in result.forces[idx]],
        "stance": result.stance[idx].astype(int).tolist(),
        "zmp": clean(result.zmp[idx]),
        "support": [clean(s) for s in result.support[idx]],
        "com": clean(result.center_of_mass()[idx, 0]),
        "err": np.nan_to_num(result.tracking_error[idx]).round(7).tolist(),
        "v": np.round(result.voltages[idx], 2).tolist(),
        "fps": 1.0 / (step * dt),
        "failed": not result.ok,
    }


def viewer_html(result, fps: float = 50.0) -> str:
    """The viewer page of a result (see the module docstring), ``fps`` frames per simulated
    second, above 0 and at most :data:`fuzzyquad.report.animation.MAX_FPS` = 100."""
    data = json.dumps(_frames(result, fps), separators=(",", ":"))
    title = f"{result.scenario}, {result.controller}: {result.status}"
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>fuzzyquad viewer: {html.escape(title)}</title>"
        "<style>body{font-family:sans-serif;margin:1em}canvas{border:1px solid #ccc;background:#fff}"
        "#info{font-family:monospace;font-size:12px;white-space:pre-wrap}</style></head><body>"
        f"<h2>{html.escape(title)} (ended at {result.t[-1]:.3f} s)</h2>"
        "<canvas id='robot' width='1000' height='420'></canvas><br>"
        "<button id='play'>play</button> <input id='slider' type='range' min='0' value='0' style='width:700px'>"
        " speed <select id='speed'><option value='0.25'>0.25x</option><option value='1' selected>1x</option>"
        "<option value='4'>4x</option></select><div id='info'></div>"
        "<p>Arrows: ground forces on the stance feet; blue dot: ZMP; red band: support interval.</p>"
        f"<script type='application/json' id='data'>{data}</script><script>{_SCRIPT}</script></body></html>"
    )


def write_viewer(result, path, fps: float = 50.0) -> Path:
    """Write the viewer of ``result`` to ``path`` (atomically)."""
    return write_atomic(Path(path), viewer_html(result, fps))

"""Line charts as inline SVG, without matplotlib: the validation report's figures.

A figure is a grid of `Panel`s (lines over a common x, labels, an optional equal-aspect view); each
line is thinned to what the figure's pixels can show (Ramer-Douglas-Peucker at a quarter pixel in
the panel's pixel frame), so a 3000-sample trace costs a few hundred points and the curve looks the same.
The SVG scales with the page (viewBox, width 100 %); text is in CSS pixels at the figure's width.
"""
from __future__ import annotations

import html as _html
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

PALETTE = {"reference": "#555555", "open_loop": "#1f77b4", "closed_loop": "#ff7f0e", "start": "#2ca02c"}
FONT = "font-family:system-ui,-apple-system,'Segoe UI',sans-serif"


@dataclass
class Line:
    x: np.ndarray
    y: np.ndarray
    label: str = ""
    color: str = "#1f77b4"
    width: float = 1.4
    dash: str = ""        # SVG stroke-dasharray, e.g. "4 3"
    opacity: float = 1.0
    marker: bool = False  # a dot at the first point instead of a line


@dataclass
class Panel:
    lines: list[Line] = field(default_factory=list)
    xlabel: str = ""
    ylabel: str = ""
    title: str = ""
    equal: bool = False           # equal scales on both axes (a view from above)
    zero_line: bool = False       # a thin line at y = 0
    legend: bool = False

    def add(self, x, y, **style) -> "Panel":
        self.lines.append(Line(np.asarray(x, float), np.asarray(y, float), **style))
        return self


def nice_ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Round tick values (1, 2, 5 x 10^k steps) covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi <= lo:
        hi = lo + (abs(lo) * 0.1 or 1.0)
    raw = (hi - lo) / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return ticks


def _tick_text(v: float, ticks: Sequence[float]) -> str:
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else abs(v) or 1.0
    digits = max(0, -int(math.floor(math.log10(step) + 1e-9))) if step < 1 else 0
    if step >= 1 and any(abs(t - round(t)) > 1e-9 for t in ticks):
        digits = 1
    return f"{v:.{digits}f}"


def simplify(px: np.ndarray, py: np.ndarray, tol: float = 0.25) -> list[np.ndarray]:
    """The pieces of a line (split at non-finite points), each as the indices Ramer-Douglas-Peucker
    keeps at tolerance `tol` (same units as px, py)."""
    ok = np.isfinite(px) & np.isfinite(py)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return []
    pieces = []
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        keep = np.zeros(len(run), bool)
        keep[0] = keep[-1] = True
        x, y = px[run], py[run]
        stack = [(0, len(run) - 1)]
        while stack:
            a, b = stack.pop()
            if b - a < 2:
                continue
            dx, dy = x[b] - x[a], y[b] - y[a]
            seg = math.hypot(dx, dy)
            xs, ys = x[a + 1:b] - x[a], y[a + 1:b] - y[a]
            d = np.abs(xs * dy - ys * dx) / seg if seg > 0 else np.hypot(xs, ys)
            k = int(np.argmax(d))
            if d[k] > tol:
                m = a + 1 + k
                keep[m] = True
                stack.append((a, m))
                stack.append((m, b))
        pieces.append(run[keep])
    return pieces


def _path_d(px: np.ndarray, py: np.ndarray, pieces: list[np.ndarray]) -> str:
    """SVG path data of the kept points, one decimal, a subpath per piece."""
    out = []
    for k in pieces:
        pts = [f"{x:.1f} {y:.1f}" for x, y in zip(px[k].tolist(), py[k].tolist())]
        out.append("M" + "L".join(pts))
    return "".join(out)


def _esc(t: object) -> str:
    return _html.escape(str(t), quote=True)


def _range(values: list[np.ndarray]) -> tuple[float, float]:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if len(v)]
    if not finite:
        return 0.0, 1.0
    lo = min(float(v.min()) for v in finite)
    hi = max(float(v.max()) for v in finite)
    if hi - lo < 1e-12 * max(abs(lo), abs(hi), 1.0):
        pad = abs(lo) * 0.05 or 0.5
        lo, hi = lo - pad, hi + pad
    return lo, hi


def panel_svg(p: Panel, x0: float, y0: float, w: float, h: float, font: float = 12.0) -> str:
    """One panel in the box (x0, y0, w, h) of the figure (pixels)."""
    left, right, top, bottom = 62.0, 10.0, 22.0 if p.title else 8.0, 40.0
    aw, ah = w - left - right, h - top - bottom
    xlo, xhi = _range([ln.x for ln in p.lines])
    ylo, yhi = _range([ln.y for ln in p.lines])
    if not p.equal:
        pad = 0.04 * (yhi - ylo)
        ylo, yhi = ylo - pad, yhi + pad
    else:  # equal scales: widen the narrower extent about its centre
        scale = max((xhi - xlo) / aw, (yhi - ylo) / ah) * 1.05
        cx, cy = 0.5 * (xlo + xhi), 0.5 * (ylo + yhi)
        xlo, xhi = cx - 0.5 * aw * scale, cx + 0.5 * aw * scale
        ylo, yhi = cy - 0.5 * ah * scale, cy + 0.5 * ah * scale
    ax0, ay0 = x0 + left, y0 + top

    def fx(v):
        return ax0 + (v - xlo) / (xhi - xlo) * aw

    def fy(v):
        return ay0 + ah - (v - ylo) / (yhi - ylo) * ah

    out = [f'<rect x="{ax0:.1f}" y="{ay0:.1f}" width="{aw:.1f}" height="{ah:.1f}" fill="#fff" stroke="#999" stroke-width="0.8"/>']
    xt, yt = nice_ticks(xlo, xhi, max(3, int(aw / 90))), nice_ticks(ylo, yhi, max(3, int(ah / 45)))
    xt = [t for t in xt if xlo <= t <= xhi]
    yt = [t for t in yt if ylo <= t <= yhi]
    grid = "".join(f"M{fx(t):.1f} {ay0:.1f}V{ay0 + ah:.1f}" for t in xt) + \
        "".join(f"M{ax0:.1f} {fy(t):.1f}H{ax0 + aw:.1f}" for t in yt)
    out.append(f'<path d="{grid}" stroke="#e3e3e3" stroke-width="0.8" fill="none"/>')
    fs = font
    for t in xt:
        out.append(f'<text x="{fx(t):.1f}" y="{ay0 + ah + fs + 3:.1f}" text-anchor="middle">{_tick_text(t, xt)}</text>')
    for t in yt:
        out.append(f'<text x="{ax0 - 5:.1f}" y="{fy(t) + fs * 0.35:.1f}" text-anchor="end">{_tick_text(t, yt)}</text>')
    if p.xlabel:
        out.append(f'<text x="{ax0 + aw / 2:.1f}" y="{ay0 + ah + 2 * fs + 8:.1f}" text-anchor="middle">{_esc(p.xlabel)}</text>')
    if p.ylabel:
        cy = ay0 + ah / 2
        out.append(f'<text x="{x0 + fs:.1f}" y="{cy:.1f}" text-anchor="middle" '
                   f'transform="rotate(-90 {x0 + fs:.1f} {cy:.1f})">{_esc(p.ylabel)}</text>')
    if p.title:
        out.append(f'<text x="{ax0 + aw / 2:.1f}" y="{y0 + fs + 2:.1f}" text-anchor="middle" font-weight="600">{_esc(p.title)}</text>')
    if p.zero_line and ylo < 0 < yhi:
        out.append(f'<path d="M{ax0:.1f} {fy(0.0):.1f}H{ax0 + aw:.1f}" stroke="#444" stroke-width="0.7"/>')
    clip = f"c{abs(hash((x0, y0, w, h, id(p)))) % 10**8}"
    out.append(f'<clipPath id="{clip}"><rect x="{ax0:.1f}" y="{ay0:.1f}" width="{aw:.1f}" height="{ah:.1f}"/></clipPath>')
    out.append(f'<g clip-path="url(#{clip})" fill="none" stroke-linejoin="round">')
    for ln in p.lines:
        px, py = fx(ln.x), fy(ln.y)
        if ln.marker:
            if len(px) and math.isfinite(px[0]) and math.isfinite(py[0]):
                out.append(f'<circle cx="{px[0]:.1f}" cy="{py[0]:.1f}" r="4" fill="{ln.color}" stroke="none"/>')
            continue
        pieces = [k for k in simplify(px, py) if len(k) >= 2]
        if not pieces:
            continue
        style = f'stroke="{ln.color}" stroke-width="{ln.width:g}"'
        if ln.dash:
            style += f' stroke-dasharray="{ln.dash}"'
        if ln.opacity < 1:
            style += f' stroke-opacity="{ln.opacity:g}"'
        out.append(f'<path {style} d="{_path_d(px, py, pieces)}"/>')
    out.append("</g>")
    if p.legend:
        items = [ln for ln in p.lines if ln.label]
        lx, ly = ax0 + 8, ay0 + 6
        widths = [len(ln.label) * fs * 0.56 + 30 for ln in items]
        bw = max(widths, default=0) + 8
        out.append(f'<rect x="{lx:.1f}" y="{ly:.1f}" width="{bw:.1f}" height="{len(items) * (fs + 5) + 6:.1f}" '
                   f'fill="#fff" fill-opacity="0.85" stroke="#ccc" stroke-width="0.6"/>')
        for i, ln in enumerate(items):
            yy = ly + 4 + (i + 0.5) * (fs + 5) + 1
            if ln.marker:
                out.append(f'<circle cx="{lx + 16:.1f}" cy="{yy:.1f}" r="4" fill="{ln.color}"/>')
            else:
                dash = f' stroke-dasharray="{ln.dash}"' if ln.dash else ""
                out.append(f'<path d="M{lx + 5:.1f} {yy:.1f}h22" stroke="{ln.color}" stroke-width="{max(ln.width, 1.5):g}"{dash}/>')
            out.append(f'<text x="{lx + 32:.1f}" y="{yy + fs * 0.35:.1f}">{_esc(ln.label)}</text>')
    return "".join(out)


def figure_svg(panels: Sequence[Panel], ncols: int = 2, width: float = 1100.0, panel_height: float = 260.0,
               title: str = "", col_widths: Sequence[float] | None = None, font: float = 12.0) -> str:
    """A grid of panels as one <svg> element (scales to the page's width)."""
    nrows = math.ceil(len(panels) / ncols)
    head = 26.0 if title else 0.0
    height = head + nrows * panel_height
    fr = list(col_widths) if col_widths else [1.0] * ncols
    cw = [width * f / sum(fr) for f in fr]
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width:.0f} {height:.0f}" width="100%" '
             f'style="max-width:{width:.0f}px;{FONT};font-size:{font:g}px" role="img">']
    if title:
        parts.append(f'<text x="{width / 2:.1f}" y="18" text-anchor="middle" font-size="{font + 2:g}" '
                     f'font-weight="600">{_esc(title)}</text>')
    for i, p in enumerate(panels):
        r, c = divmod(i, ncols)
        parts.append(panel_svg(p, sum(cw[:c]), head + r * panel_height, cw[c], panel_height, font))
    parts.append("</svg>")
    return "".join(parts)

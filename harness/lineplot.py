"""Line charts without matplotlib: the validation report's figures, as inline SVG or as PNG.

A figure is a grid of `Panel`s (lines over a common x, labels, an optional equal-aspect view); each
line is thinned to what the figure's pixels can show (Ramer-Douglas-Peucker at a quarter pixel in
the panel's pixel frame), so a 3000-sample trace costs a few hundred points and the curve looks the same.
The layout draws on a canvas: `SvgCanvas` (the SVG scales with the page: viewBox, width 100 %) or
`PngCanvas` (Pillow, drawn at twice the size and reduced for smooth lines, saved with a 64-colour
palette): `figure_svg` and `figure_png` give the same figure.
"""
from __future__ import annotations

import html as _html
import math
import uuid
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


def _finite_runs(px: np.ndarray, py: np.ndarray) -> list[np.ndarray]:
    """The indices of the finite stretches of a line (no thinning: a raster canvas draws every point)."""
    idx = np.flatnonzero(np.isfinite(px) & np.isfinite(py))
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(idx) else []


def _path_d(px: np.ndarray, py: np.ndarray, pieces: list[np.ndarray]) -> str:
    """SVG path data of the kept points, a subpath per piece: the first point absolute, the others as
    moves relative to it in half pixels (the viewBox is in pixels of a 1100 px wide figure, so half a
    pixel is below what a reader sees and the page stays small)."""
    out = []
    for k in pieces:
        hx = np.rint(np.asarray(px[k], float) * 2.0).astype(np.int64)
        hy = np.rint(np.asarray(py[k], float) * 2.0).astype(np.int64)
        parts = [f"M{hx[0] / 2:g} {hy[0] / 2:g}"]
        dx, dy = np.diff(hx), np.diff(hy)
        moves = [f"{a / 2:g} {b / 2:g}" for a, b in zip(dx.tolist(), dy.tolist()) if a or b]
        if moves:
            parts.append("l" + " ".join(moves))
        elif len(k) > 1:
            parts.append("l0 0")
        out.append("".join(parts))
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


class SvgCanvas:
    """Collects SVG elements (coordinates in figure pixels)."""

    thin = True  # lines are thinned to the pixels (simplify): every point costs bytes

    def __init__(self, width: float, height: float, font: float) -> None:
        self.width, self.height, self.font = width, height, font
        self.parts: list[str] = []
        self._clips: dict[tuple, str] = {}
        self._prefix = uuid.uuid4().hex[:8]

    def rect(self, x, y, w, h, fill="#fff", stroke="#999", sw=0.8, opacity=1.0):
        op = f' fill-opacity="{opacity:g}"' if opacity < 1 else ""
        self.parts.append(f'<rect x="{x:.0f}" y="{y:.0f}" width="{w:.0f}" height="{h:.0f}" fill="{fill}"{op} '
                          f'stroke="{stroke}" stroke-width="{sw:g}"/>')

    def segments(self, segs: list[tuple[float, float, float, float]], color: str, sw: float):
        d = "".join(f"M{a:.0f} {b:.0f}L{c:.0f} {e:.0f}" for a, b, c, e in segs)
        self.parts.append(f'<path d="{d}" stroke="{color}" stroke-width="{sw:g}" fill="none"/>')

    def text(self, x, y, s, anchor="middle", bold=False, rotate=False, size=None):
        attrs = f' text-anchor="{anchor}"'
        if bold:
            attrs += ' font-weight="600"'
        if size:
            attrs += f' font-size="{size:g}"'
        if rotate:
            attrs += f' transform="rotate(-90 {x:.0f} {y:.0f})"'
        self.parts.append(f'<text x="{x:.0f}" y="{y:.0f}"{attrs}>{_esc(s)}</text>')

    def circle(self, x, y, r, color):
        self.parts.append(f'<circle cx="{x:.0f}" cy="{y:.0f}" r="{r:g}" fill="{color}" stroke="none"/>')

    def polyline(self, px, py, pieces, color, sw, dash="", opacity=1.0, clip=None):
        style = f'stroke="{color}" stroke-width="{sw:g}" fill="none" stroke-linejoin="round"'
        if dash:
            style += f' stroke-dasharray="{dash}"'
        if opacity < 1:
            style += f' stroke-opacity="{opacity:g}"'
        if clip is not None:
            cid = self._clips.get(tuple(clip))
            if cid is None:   # one clip path per panel box; ids unique on the page (figures come from workers)
                cid = f"k{self._prefix}_{len(self._clips) + 1}"
                self._clips[tuple(clip)] = cid
                x, y, w, h = clip
                self.parts.append(f'<clipPath id="{cid}"><rect x="{x:.0f}" y="{y:.0f}" width="{w:.0f}" '
                                  f'height="{h:.0f}"/></clipPath>')
            style += f' clip-path="url(#{cid})"'
        self.parts.append(f'<path {style} d="{_path_d(px, py, pieces)}"/>')

    def result(self) -> str:
        return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {self.width:.0f} {self.height:.0f}" width="100%" '
                f'style="max-width:{self.width:.0f}px;{FONT};font-size:{self.font:g}px" role="img">'
                + "".join(self.parts) + "</svg>")


def _font_file(bold: bool = False) -> str | None:
    """DejaVu Sans as matplotlib ships it (located without importing matplotlib)."""
    import importlib.util
    from pathlib import Path
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        return None
    f = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / ("DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf")
    return str(f) if f.is_file() else None


class PngCanvas:
    """Draws the same elements with Pillow at `scale` times the size, then reduces (smooth lines)."""

    thin = False  # Pillow draws every point in C, faster than thinning them in Python

    def __init__(self, width: float, height: float, font: float, scale: int = 2) -> None:
        from PIL import Image, ImageDraw, ImageFont
        self._Image, self._ImageFont = Image, ImageFont
        self.width, self.height, self.font, self.k = width, height, font, scale
        self.img = Image.new("RGB", (int(round(width * scale)), int(round(height * scale))), "white")
        self.draw = ImageDraw.Draw(self.img)
        self._fonts: dict = {}
        self._texts: list = []

    def _f(self, size: float, bold: bool):
        key = (round(size), bold)
        if key not in self._fonts:
            path = _font_file(bold)
            self._fonts[key] = (self._ImageFont.truetype(path, key[0]) if path else
                                self._ImageFont.load_default(size=key[0]))
        return self._fonts[key]

    def rect(self, x, y, w, h, fill="#fff", stroke="#999", sw=0.8, opacity=1.0):
        k = self.k
        self.draw.rectangle([x * k, y * k, (x + w) * k, (y + h) * k], fill=fill, outline=stroke,
                            width=max(1, round(sw * k)))

    def segments(self, segs, color, sw):
        k = self.k
        for a, b, c, e in segs:
            self.draw.line([a * k, b * k, c * k, e * k], fill=color, width=max(1, round(sw * k)))

    def text(self, x, y, s, anchor="middle", bold=False, rotate=False, size=None):
        # drawn after the reduction, at the final size (FreeType smooths glyphs itself)
        self._texts.append((x, y, str(s), anchor, bold, rotate, size))

    def _draw_text(self, img, draw, x, y, s, anchor, bold, rotate, size):
        f = self._f(size or self.font, bold)
        a = {"middle": "m", "end": "r", "start": "l"}[anchor] + "s"  # baseline anchored, like SVG
        if not rotate:
            draw.text((x, y), s, fill="#222222", font=f, anchor=a)
            return
        from PIL import ImageDraw
        box = draw.textbbox((0, 0), s, font=f, anchor="ls")
        w, h = box[2] - box[0] + 4, box[3] - box[1] + 4
        tile = self._Image.new("RGBA", (w, h), (255, 255, 255, 0))
        ImageDraw.Draw(tile).text((2 - box[0], 2 - box[1]), s, fill="#222222", font=f, anchor="ls")
        tile = tile.rotate(90, expand=True)
        img.paste(tile, (int(x - tile.width / 2), int(y - tile.height / 2)), tile)

    def circle(self, x, y, r, color):
        k = self.k
        self.draw.ellipse([(x - r) * k, (y - r) * k, (x + r) * k, (y + r) * k], fill=color)

    def polyline(self, px, py, pieces, color, sw, dash="", opacity=1.0, clip=None):
        k = self.k
        if opacity < 1:  # blend the colour with white (lines are drawn on white panels)
            rgb = tuple(int(color[i:i + 2], 16) for i in (1, 3, 5))
            color = "#" + "".join(f"{round(255 - opacity * (255 - c)):02x}" for c in rgb)
        width = max(1, round(sw * k))
        if clip is not None:
            x0, y0, w, h = clip
            px = np.clip(px, x0 - 2, x0 + w + 2)
            py = np.clip(py, y0 - 2, y0 + h + 2)
        for idx in pieces:
            idx = _per_column(px, py, idx, 1.0 / k)
            pts = list(zip((px[idx] * k).tolist(), (py[idx] * k).tolist()))
            if dash:
                on, off = (float(v) * k for v in dash.split()[:2])
                pts_list = _dashes(pts, on, off)
            else:
                pts_list = [pts]
            for p in pts_list:
                if len(p) >= 2:
                    self.draw.line(p, fill=color, width=width, joint="curve" if width > 2 * k else None)

    def result(self) -> bytes:
        import io

        from PIL import ImageDraw
        img = self.img.reduce(self.k)
        draw = ImageDraw.Draw(img)
        for item in self._texts:
            self._draw_text(img, draw, *item)
        img = img.quantize(colors=64, method=self._Image.Quantize.FASTOCTREE, dither=self._Image.Dither.NONE)
        buf = io.BytesIO()
        img.save(buf, format="PNG", compress_level=6)
        return buf.getvalue()


def _per_column(px: np.ndarray, py: np.ndarray, idx: np.ndarray, col: float) -> np.ndarray:
    """For a line whose x increases: per column `col` pixels wide the first, lowest, highest and last
    point (what a raster can show of it); other lines unchanged."""
    if len(idx) < 64:
        return idx
    x = px[idx]
    if np.any(np.diff(x) < 0):
        return idx
    c = np.floor((x - x[0]) / col).astype(np.int64)
    starts = np.flatnonzero(np.concatenate([[True], c[1:] != c[:-1]]))
    if len(starts) * 4 >= len(idx):
        return idx
    y = py[idx]
    ends = np.concatenate([starts[1:], [len(idx)]]) - 1
    lo = np.minimum.reduceat(y, starts)
    hi = np.maximum.reduceat(y, starts)
    # positions of the extremes inside each column
    seg = np.repeat(np.arange(len(starts)), np.diff(np.concatenate([starts, [len(idx)]])))
    is_lo = y == lo[seg]
    is_hi = y == hi[seg]
    first_lo = np.full(len(starts), -1)
    first_hi = np.full(len(starts), -1)
    pos = np.arange(len(idx))
    first_lo[seg[is_lo][::-1]] = pos[is_lo][::-1]
    first_hi[seg[is_hi][::-1]] = pos[is_hi][::-1]
    keep = np.unique(np.concatenate([starts, ends, first_lo, first_hi]))
    return idx[keep]


def _dashes(pts: list[tuple[float, float]], on: float, off: float) -> list[list[tuple[float, float]]]:
    """The dashes of a polyline: pieces `on` long separated by gaps `off` long."""
    out, cur, pos, drawing = [], [pts[0]], 0.0, True
    for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:]):
        seg = math.hypot(x1 - x0, y1 - y0)
        t = 0.0
        while seg - t > 1e-9:
            left = (on if drawing else off) - pos
            step = min(left, seg - t)
            t += step
            pos += step
            p = (x0 + (x1 - x0) * t / seg, y0 + (y1 - y0) * t / seg)
            if drawing:
                cur.append(p)
            if pos >= (on if drawing else off) - 1e-9:
                if drawing:
                    out.append(cur)
                drawing, pos = not drawing, 0.0
                cur = [p]
    if drawing and len(cur) >= 2:
        out.append(cur)
    return out


def draw_panel(cv, p: Panel, x0: float, y0: float, w: float, h: float) -> None:
    """One panel in the box (x0, y0, w, h) of the figure (pixels), drawn on canvas `cv`."""
    fs = cv.font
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
        return ax0 + (np.asarray(v, float) - xlo) / (xhi - xlo) * aw

    def fy(v):
        return ay0 + ah - (np.asarray(v, float) - ylo) / (yhi - ylo) * ah

    cv.rect(ax0, ay0, aw, ah)
    xt = [v for v in nice_ticks(xlo, xhi, max(3, int(aw / 90))) if xlo <= v <= xhi]
    yt = [v for v in nice_ticks(ylo, yhi, max(3, int(ah / 45))) if ylo <= v <= yhi]
    grid = [(float(fx(v)), ay0, float(fx(v)), ay0 + ah) for v in xt] + \
        [(ax0, float(fy(v)), ax0 + aw, float(fy(v))) for v in yt]
    cv.segments(grid, "#e3e3e3", 0.8)
    for v in xt:
        cv.text(float(fx(v)), ay0 + ah + fs + 3, _tick_text(v, xt))
    for v in yt:
        cv.text(ax0 - 5, float(fy(v)) + fs * 0.35, _tick_text(v, yt), anchor="end")
    if p.xlabel:
        cv.text(ax0 + aw / 2, ay0 + ah + 2 * fs + 8, p.xlabel)
    if p.ylabel:
        cv.text(x0 + fs, ay0 + ah / 2, p.ylabel, rotate=True)
    if p.title:
        cv.text(ax0 + aw / 2, y0 + fs + 2, p.title, bold=True)
    if p.zero_line and ylo < 0 < yhi:
        cv.segments([(ax0, float(fy(0.0)), ax0 + aw, float(fy(0.0)))], "#444444", 0.7)
    box = (ax0, ay0, aw, ah)
    for ln in p.lines:
        px, py = fx(ln.x), fy(ln.y)
        if ln.marker:
            if len(px) and math.isfinite(px[0]) and math.isfinite(py[0]):
                cv.circle(float(px[0]), float(py[0]), 4, ln.color)
            continue
        pieces = _finite_runs(px, py)
        if cv.thin:  # per half-pixel column first (cheap), then Ramer-Douglas-Peucker on what is left
            thinned = []
            for run in pieces:
                r = _per_column(px, py, run, 0.5)
                thinned += [r[s] for s in simplify(px[r], py[r], tol=0.75)]
            pieces = thinned
        pieces = [k for k in pieces if len(k) >= 2]
        if pieces:
            cv.polyline(px, py, pieces, ln.color, ln.width, ln.dash, ln.opacity, clip=box)
    if p.legend:
        items = [ln for ln in p.lines if ln.label]
        if not items:
            return
        lx, ly = ax0 + 8, ay0 + 6
        bw = max(len(ln.label) * fs * 0.56 + 30 for ln in items) + 8
        cv.rect(lx, ly, bw, len(items) * (fs + 5) + 6, fill="#ffffff", stroke="#cccccc", sw=0.6, opacity=0.85)
        for i, ln in enumerate(items):
            yy = ly + 4 + (i + 0.5) * (fs + 5) + 1
            if ln.marker:
                cv.circle(lx + 16, yy, 4, ln.color)
            else:
                cv.polyline(np.array([lx + 5, lx + 27]), np.array([yy, yy]), [np.array([0, 1])], ln.color,
                            max(ln.width, 1.5), ln.dash, ln.opacity)
            cv.text(lx + 32, yy + fs * 0.35, ln.label, anchor="start")


def _layout(cv, panels: Sequence[Panel], ncols: int, width: float, panel_height: float, title: str,
            col_widths: Sequence[float] | None, head: float) -> None:
    fr = list(col_widths) if col_widths else [1.0] * ncols
    cw = [width * f / sum(fr) for f in fr]
    if title:
        cv.text(width / 2, 18, title, bold=True, size=cv.font + 2)
    for i, p in enumerate(panels):
        r, c = divmod(i, ncols)
        draw_panel(cv, p, sum(cw[:c]), head + r * panel_height, cw[c], panel_height)


def _size(panels, ncols, panel_height, title) -> tuple[float, float]:
    head = 26.0 if title else 0.0
    return head, head + math.ceil(len(panels) / ncols) * panel_height


def _figure(canvas, panels, ncols, width, panel_height, title, col_widths, font):
    head, height = _size(panels, ncols, panel_height, title)
    cv = canvas(width, height, font)
    _layout(cv, panels, ncols, width, panel_height, title, col_widths, head)
    return cv.result()


def figure_svg(panels: Sequence[Panel], ncols: int = 2, width: float = 1100.0, panel_height: float = 260.0,
               title: str = "", col_widths: Sequence[float] | None = None, font: float = 12.0) -> str:
    """A grid of panels as one <svg> element (scales to the page's width)."""
    return _figure(SvgCanvas, panels, ncols, width, panel_height, title, col_widths, font)


def figure_png(panels: Sequence[Panel], ncols: int = 2, width: float = 1100.0, panel_height: float = 260.0,
               title: str = "", col_widths: Sequence[float] | None = None, font: float = 12.0) -> bytes:
    """The same figure as PNG bytes, `width` pixels wide (64-colour palette)."""
    return _figure(PngCanvas, panels, ncols, width, panel_height, title, col_widths, font)

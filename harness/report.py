"""Self-contained HTML reports: every plot an inline SVG element or base64 PNG, no script, no network.

Any module can contribute a section: build a `Report` and call

    report.add_section("Equilibrium manifold", html="<p>...</p>", images=[fig, ("caption", png_bytes)])

images are matplotlib figures (rendered and closed here), PNG bytes, SVG markup (a str starting with
"<svg", inlined as is), or (caption, image) pairs. `Report.write(path)` writes the file atomically
(temporary file + os.replace), so an existing report is replaced whole or not at all.

The validation sections (plots per case and mode, the metrics table, the identity of what was
tested) are built by `validation_sections`.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html as _html
import io
import math
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence, Union

import numpy as np

from harness.crosscheck import atomic_write_text
from harness.metrics import SIGNAL_UNITS, Comparison

ImageLike = Union[bytes, str, "matplotlib.figure.Figure"]  # noqa: F821 - a string annotation; matplotlib loads lazily


def pyplot():
    """matplotlib's pyplot on the Agg backend (imported on first use: the CLI starts without it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em auto;max-width:1200px;color:#222;
     line-height:1.4;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em} h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
h3{margin-top:1.5em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right} th{background:#f0f0f0}
td.l,th.l,div.l{text-align:left}
.pass{background:#d9f2d9} .fail{background:#f8d0d0;font-weight:bold} .na{color:#888}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #ddd} figcaption{font-size:.85em;color:#555}
figure svg{display:block;height:auto}
.verdict td{text-align:left} .at{white-space:nowrap} .limits{background:#fafafa;border-left:4px solid #bbb;padding:.4em .8em}
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.8em;white-space:pre-wrap}
nav ul{columns:2} .small{font-size:.85em;color:#555} code{background:#f3f3f3;padding:0 .2em}
"""


def esc(text: object) -> str:
    return _html.escape(str(text), quote=True)


def figure_png(fig, dpi: int = 90) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    pyplot().close(fig)
    return buf.getvalue()


def compact_png(png: bytes, colors: int = 128) -> bytes:
    """The PNG with a palette of `colors` (plots have few colours; no dithering), if that is smaller."""
    from PIL import Image
    try:
        img = Image.open(io.BytesIO(png))
        img.load()
    except Exception:  # not a PNG Pillow reads: leave it as it is
        return png
    if img.mode == "P":
        return png
    pal = img.convert("RGB").quantize(colors=colors, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    pal.save(buf, format="PNG", optimize=True)
    out = buf.getvalue()
    return out if len(out) < len(png) else png


def img_tag(png: bytes, alt: str = "") -> str:
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


@dataclass
class Section:
    title: str
    html: str = ""
    images: list[tuple[str, bytes | str]] = field(default_factory=list)  # PNG bytes or SVG markup
    anchor: str = ""


class Report:
    def __init__(self, title: str, intro_html: str = "") -> None:
        self.title = title
        self.intro_html = intro_html
        self.sections: list[Section] = []

    def add_section(self, title: str, html: str = "", images: Iterable[ImageLike | tuple[str, ImageLike]] = ()
                    ) -> Section:
        pngs: list[tuple[str, bytes]] = []
        for item in images:
            caption, img = item if isinstance(item, tuple) else ("", item)
            pngs.append((caption, img if isinstance(img, (bytes, bytearray, str)) else figure_png(img)))
        section = Section(title=title, html=html, images=pngs, anchor=f"s{len(self.sections) + 1}")
        self.sections.append(section)
        return section

    def extend(self, sections: Iterable[Section]) -> None:
        for s in sections:
            s.anchor = f"s{len(self.sections) + 1}"
            self.sections.append(s)

    def render(self) -> str:
        now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                 f"<title>{esc(self.title)}</title><style>{CSS}</style></head><body>",
                 f"<h1>{esc(self.title)}</h1>", f'<p class="small">Written {now}.</p>', self.intro_html]
        if len(self.sections) > 1:
            parts.append("<nav><ul>" + "".join(f'<li><a href="#{s.anchor}">{esc(s.title)}</a></li>'
                                               for s in self.sections) + "</ul></nav>")
        for s in self.sections:
            parts.append(f'<section id="{s.anchor}"><h2>{esc(s.title)}</h2>{s.html}')
            for caption, png in s.images:
                body = png if isinstance(png, str) else img_tag(png, caption or s.title)
                parts.append(f"<figure>{body}"
                             + (f"<figcaption>{esc(caption)}</figcaption>" if caption else "") + "</figure>")
            parts.append("</section>")
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        atomic_write_text(path, self.render())
        return path


# -- identity of what was tested

def git_revision(root: Path | None = None) -> str:
    """The git revision of the checkout at `root` (default: the current directory)."""
    root = Path.cwd() if root is None else root
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (git not available)"
    if not rev:
        return "unknown (not a git checkout)"
    return rev + (" (with uncommitted changes)" if dirty else "")


def table_html(header: Sequence[str], rows: Iterable[Sequence[object]], left: int = 1,
               row_classes: Sequence[str] | None = None) -> str:
    out = ["<table><tr>" + "".join(f'<th class="{"l" if i < left else ""}">{esc(h)}</th>'
                                   for i, h in enumerate(header)) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{row_classes[k]}"' if row_classes and row_classes[k] else ""
        out.append(f"<tr{cls}>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>'
                                          for i, c in enumerate(row)) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _num(v: float | None, digits: int = 4) -> str:
    if v is None:
        return ""
    v = float(v)
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}g}"


KEY_SIGNALS = ("path_error", "v_x", "v_y", "psi_dot", "load_front")


def key_metrics_table_html(comparisons: Sequence[Comparison]) -> str:
    """One row per case and mode: RMS / max of the key errors, the load correlation, the verdict.
    A cell is coloured by its own pass/fail."""
    head = ['<th class="l">case</th><th class="l">mode</th><th class="l">verdict</th>']
    head += [f"<th>{esc(s)} [{esc(SIGNAL_UNITS[s])}]<br><span class=\"small\">rms / max</span></th>" for s in KEY_SIGNALS]
    head += ['<th>load r<br><span class="small">front</span></th>', '<th class="l">run</th>']
    rows = ["<table><tr>" + "".join(head) + "</tr>"]
    cls = {True: "pass", False: "fail", None: "na"}
    word = {True: "pass", False: "FAIL", None: "not judged"}
    for c in comparisons:
        cells = [f'<td class="l">{esc(c.case)}</td>', f'<td class="l">{esc(c.mode)}</td>',
                 f'<td class="l {cls[c.passed]}">{word[c.passed]}</td>']
        for s in KEY_SIGNALS:
            m = c.metric(s)
            cells.append(f'<td class="{cls[m.passed]}">{_num(m.rms_error, 3)} / {_num(m.max_error, 3)}</td>')
        m = c.metric("load_front_correlation")
        cells.append(f'<td class="{cls[m.passed]}">{_corr(m.correlation)}</td>')
        cells.append(f'<td class="l">{esc(c.failure or "ran through")}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    rows.append("</table>")
    return "".join(rows)


def _corr(r: float | None) -> str:
    if r is None or not math.isfinite(r):
        return "n/a"
    return f"{r:.5f}" if r > 0.999 else f"{r:.3f}"


# -- plots

MODE_STYLE = {"open_loop": dict(color="tab:blue", lw=1.2), "closed_loop": dict(color="tab:orange", lw=1.2)}
REF_STYLE = dict(color="k", lw=1.6, alpha=0.55)


def case_figures(case, traces: Mapping[str, object], comparisons: Mapping[str, Comparison]) -> list[tuple[str, bytes]]:
    """Plots of one case: path, speeds, yaw rate, axle loads (against time), errors against station."""
    plt = pyplot()
    ref = case.reference
    win = (ref.time >= case.start_time - 1e-9) & (ref.time <= case.stop_time + 1e-9)
    rt = ref.time[win]
    out: list[tuple[str, bytes]] = []

    fig, ax = plt.subplots(figsize=(10, 5))
    ax.plot(ref["y"][win], ref["x"][win], label="reference", **REF_STYLE)
    for mode, tr in traces.items():
        ax.plot(tr["y"], tr["x"], label=f"FMU {mode.replace('_', ' ')}", **MODE_STYLE.get(mode, {}))
    ax.plot(ref["y"][win][:1], ref["x"][win][:1], "go", label="start")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{case.name}: path (NED, seen from above)")
    out.append((f"{case.name}: path of the reference car and of the FMU", figure_png(fig)))

    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    panels = [("v_x", "v_x [m/s]", 1.0), ("v_y", "v_y [m/s]", 1.0), ("psi_dot", "yaw rate psi_dot [deg/s]",
              180 / np.pi), ("psi", "heading psi [deg]", 180 / np.pi), ("load_front", "front axle load [N]", 1.0),
              ("load_rear", "rear axle load [N]", 1.0)]
    for ax, (name, label, scale) in zip(axes.flat, panels):
        ax.plot(rt, ref[name][win] * scale, label="reference", **REF_STYLE)
        for mode, tr in traces.items():
            ax.plot(tr.time, tr[name] * scale, label=mode.replace("_", " "), **MODE_STYLE.get(mode, {}))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{case.name}: speeds, yaw rate, heading and axle loads")
    fig.tight_layout()
    out.append((f"{case.name}: speeds (body frame at the rear contact point), yaw rate, axle loads", figure_png(fig)))

    if comparisons:
        fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
        panels = [("path_error", "path error [m] (+ right)"), ("v_x", "v_x error [m/s]"),
                  ("v_y", "v_y error [m/s]"), ("load_front", "front load error [N]")]
        for ax, (name, label) in zip(axes.flat, panels):
            for mode, c in comparisons.items():
                ax.plot(c.station, c.errors[name], label=mode.replace("_", " "), **MODE_STYLE.get(mode, {}))
            ax.axhline(0, color="k", lw=0.6)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("station along the path [m]")
        fig.suptitle(f"{case.name}: errors (FMU - reference) along the path")
        fig.tight_layout()
        out.append((f"{case.name}: errors against the reference's station", figure_png(fig)))
    return out


FIGURE_KINDS = ("png", "svg", "matplotlib")


def case_figures_drawn(case, traces: Mapping[str, object], comparisons: Mapping[str, Comparison],
                       kind: str = "png") -> list[tuple[str, bytes | str]]:
    """The plots of one case drawn by harness.lineplot, as PNG (kind="png") or inline SVG ("svg"): the path
    seen from above beside the lateral offset from the reference's path against station; speeds, yaw
    rate, heading and axle loads against time; the other errors against station."""
    from harness.lineplot import PALETTE, Panel, figure_png, figure_svg
    figure_svg = figure_svg if kind == "svg" else figure_png
    ref = case.reference
    win = (ref.time >= case.start_time - 1e-9) & (ref.time <= case.stop_time + 1e-9)
    rt = ref.time[win]
    words = {"open_loop": "open loop", "closed_loop": "closed loop"}
    ref_style = dict(color=PALETTE["reference"], width=2.2, opacity=0.6)
    out: list[tuple[str, str]] = []

    above = Panel(xlabel="east y [m]", ylabel="north x [m]", title="from above", equal=True,
                  legend=True)
    above.add(ref["y"][win], ref["x"][win], label="reference", **ref_style)
    for mode, tr in traces.items():
        above.add(tr["y"], tr["x"], label=f"FMU {words.get(mode, mode)}", color=PALETTE.get(mode, "#333"), width=1.3)
    above.add(ref["y"][win][:1], ref["x"][win][:1], label="start", color=PALETTE["start"], marker=True)
    offsets = []
    for mode, c in comparisons.items():
        if not len(c.station):
            continue
        m = c.metric("path_error")
        judged = "judged" if m.bound is not None else "drift, informational"
        pn = Panel(xlabel="station along the reference's path [m]", ylabel="offset from the reference path [m]",
                   title=f"{words.get(mode, mode)} ({judged})", zero_line=True)
        pn.add(c.station, c.errors["path_error"], color=PALETTE.get(mode, "#333"))
        if m.bound is not None and m.bound.max is not None:
            pn.legend = True
            for sign in (1, -1):
                pn.add(c.station[[0, -1]], [sign * m.bound.max] * 2, color="#c00", width=1, dash="5 4",
                       label=f"bound ±{m.bound.max:g} m" if sign > 0 else "")
        offsets.append(pn)
    out.append((f"{case.name}: the paths of the reference car and of the FMU seen from above (left), and how far the "
                "FMU runs beside the reference car's path, against the station along it (dashed: the judged maximum)",
                figure_svg([above] + offsets, ncols=1 + len(offsets), col_widths=[1] + [1.45] * len(offsets),
                           panel_height=300)))

    panels = []
    for name, label, scale in (("v_x", "v_x [m/s]", 1.0), ("v_y", "v_y [m/s]", 1.0),
                               ("psi_dot", "yaw rate [deg/s]", 180 / np.pi), ("psi", "heading psi [deg]", 180 / np.pi),
                               ("load_front", "front axle load [N]", 1.0), ("load_rear", "rear axle load [N]", 1.0)):
        pn = Panel(xlabel="time [s]", ylabel=label, legend=not panels)
        pn.add(rt, ref[name][win] * scale, label="reference", **ref_style)
        for mode, tr in traces.items():
            pn.add(tr.time, tr[name] * scale, label=f"FMU {words.get(mode, mode)}", color=PALETTE.get(mode, "#333"),
                   width=1.2)
        panels.append(pn)
    out.append((f"{case.name}: speeds of the rear contact point in the body frame, yaw rate, heading and axle loads "
                "against time", figure_svg(panels, ncols=2, panel_height=190)))

    if comparisons:
        panels = []
        for name, label, scale in (("v_x", "v_x error [m/s]", 1.0), ("v_y", "v_y error [m/s]", 1.0),
                                   ("psi_dot", "yaw rate error [deg/s]", 180 / np.pi),
                                   ("load_front", "front load error [N]", 1.0)):
            pn = Panel(xlabel="station along the reference's path [m]", ylabel=label, zero_line=True, legend=not panels)
            for mode, c in comparisons.items():
                if len(c.station):
                    pn.add(c.station, c.errors[name] * scale, label=words.get(mode, mode), color=PALETTE.get(mode, "#333"))
            panels.append(pn)
        out.append((f"{case.name}: errors (FMU minus reference) at the reference's samples, against its station",
                    figure_svg(panels, ncols=2, panel_height=190)))
    return out


def case_figures_for(case, traces, comparisons, kind: str = "png") -> list[tuple[str, bytes | str]]:
    """The case's figures: "png" or "svg" drawn by harness.lineplot, "matplotlib" the former figures."""
    if kind not in FIGURE_KINDS:
        raise ValueError(f"figure kind must be one of {', '.join(FIGURE_KINDS)}, got {kind!r}")
    if kind == "matplotlib":
        return case_figures(case, traces, comparisons)
    return case_figures_drawn(case, traces, comparisons, kind)


# -- the validation sections

def identity_html(identity: Mapping[str, object]) -> str:
    rows = [[esc(k), f"<code>{esc(v)}</code>"] for k, v in identity.items()]
    return table_html(["item", "value"], rows, left=2)


def _round_value(v: object) -> str:
    """A parameter value for reading: 4 significant digits (no exponent below 10^6), strings as they are."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    if 1e-3 <= abs(v) < 1e6:
        digits = max(0, 3 - int(math.floor(math.log10(abs(v)))))
        text = f"{v:.{digits}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    return f"{v:.4g}"


def parameters_html(parameters_by_case: Mapping[str, Mapping[str, object]],
                    units: Mapping[str, str] | None = None) -> str:
    """One table of the parameters given to the FMU, a column per distinct parameter set; values rounded
    to 4 significant digits, units from the FMU's model description."""
    units = units or {}
    sets: list[tuple[list[str], Mapping[str, object]]] = []
    for case, params in parameters_by_case.items():
        for names, p in sets:
            if dict(p) == dict(params):
                names.append(case)
                break
        else:
            sets.append(([case], params))
    keys = sorted({k for _, p in sets for k in p})
    n_cases = len(parameters_by_case)
    header = ["parameter", "unit"] + [(f"value (all {n_cases} cases)" if len(n) == n_cases and n_cases > 1
                                       else ", ".join(n)) for n, _ in sets]

    def cell(p, k):
        if k not in p:
            return "(FMU default)"
        return esc(_round_value(p[k]))
    rows = [[esc(k), esc(units.get(k, "") or "")] + [cell(p, k) for _, p in sets] for k in keys]
    return table_html(header, rows, left=2)


# -- what was validated against what

KNOWN_LIMITS = (
    "Known limits of the comparison. Open loop replays the reference's own inputs without any feedback, so "
    "positions and headings drift: every small difference in speed or yaw rate is integrated over the whole "
    "manoeuvre, and position errors of metres after a minute say little about the model; they are shown, not "
    "judged (speeds, yaw rate and loads are judged, and the paths are judged in closed loop, where the same "
    "driver as the reference's closes the loop). LT-CAR is a rigid car: its load transfer is instantaneous "
    "(the axle loads follow the accelerations at once, m a h / l), while the reference multi-body model "
    "carries its body on springs and dampers, so its loads lag, overshoot at the onset of braking and vary "
    "through roll-pitch coupling at constant speed. Load errors of a few hundred newtons and weak load "
    "correlations where the loads barely vary are therefore expected, not defects; the load bounds allow "
    "for them (reference_data/README.md, Thresholds).")


def _provenance(case) -> dict:
    import json
    f = Path(case.directory) / "provenance.json"
    try:
        return json.loads(f.read_text()) if f.is_file() else {}
    except (OSError, ValueError):
        return {}


def _reference_text(case) -> str:
    g = _provenance(case).get("generator") or {}
    if not g:
        return "the case's reference trace (no provenance.json)"
    parts = [f"{g.get('package', '?')} {g.get('version', '')}".strip()]
    if g.get("model"):
        parts.append(str(g["model"]))
    if g.get("vehicle"):
        parts.append(str(g["vehicle"]))
    return ", ".join(parts)


def _which(names: Sequence[str], cases) -> str:
    return f"all {len(names)} cases" if len(names) == len(cases) and len(cases) > 1 else ", ".join(names)


def tested_against_html(cases, comparisons: Sequence[Comparison], identity: Mapping[str, object],
                        parameters_by_case: Mapping[str, Mapping[str, object]]) -> str:
    """The top of the report: what was validated against what, the verdict per case and mode, the limits."""
    refs: dict[str, list[str]] = {}
    for case in cases:
        refs.setdefault(_reference_text(case), []).append(case.name)
    presets: dict[str, list[str]] = {}
    for case in cases:
        presets.setdefault(str(parameters_by_case.get(case.name, {}).get("car", "?")), []).append(case.name)
    sha = str(identity.get("FMU sha256", ""))
    rows = [["FMU under test", f"<code>{esc(identity.get('model name', ''))}</code>, "
             f"GUID <code>{esc(identity.get('FMU GUID', ''))}</code>, "
             f"sha256 <code>{esc(sha[:16])}...</code> (full identity at the end)"]]
    for text, names in refs.items():
        rows.append(["reference", f"{esc(text)} <span class=\"small\">({esc(_which(names, cases))})</span>"])
    for name, names in presets.items():
        rows.append(["car the FMU ran with", f"preset <code>{esc(name)}</code> (named by each case's thresholds.json "
                     f"unless <code>--car</code> was given; fitted to the reference car, reference_data/README.md) "
                     f"<span class=\"small\">({esc(_which(names, cases))})</span>"])
    rows.append(["thresholds", "each case's <code>thresholds.json</code>: bounds on the RMS and maximum error per "
                 "signal and mode, their rationale in reference_data/README.md (Thresholds); a signal without a bound "
                 "is informational, with the reason given in its row"])
    html = table_html(["item", "what"], rows, left=2)
    modes = list(dict.fromkeys(c.mode for c in comparisons))
    word = {True: "PASS", False: "FAIL", None: "not judged"}
    cls = {True: "pass", False: "fail", None: "na"}
    by = {(c.case, c.mode): c for c in comparisons}
    vrows, vcls = [], []
    for case in cases:
        cells = [esc(case.name)]
        for mode in modes:
            c = by.get((case.name, mode))
            if c is None:
                cells.append("")
                continue
            judged = [m for m in c.metrics if m.passed is not None]
            failed = [m.signal for m in judged if m.passed is False]
            detail = f"{len(judged) - len(failed)}/{len(judged)} judged metrics pass"
            if failed:
                detail += ": " + ", ".join(failed) + " fail"
            cells.append(f'<span class="{cls[c.passed]}">&nbsp;{word[c.passed]}&nbsp;</span> '
                         f'<span class="small">{esc(detail)}</span>')
        vrows.append(cells)
        vcls.append("")
    html += "<h3>Verdict per case and mode</h3>" + table_html(["case"] + [m.replace("_", " ") for m in modes], vrows,
                                                                left=1 + len(modes))
    html += f'<p class="limits">{esc(KNOWN_LIMITS)}</p>'
    return html


# -- judged or informational

def informational_reason(c: Comparison, m, case=None) -> str:
    """Why a metric without a bound is shown but not judged (the text of its row)."""
    open_loop = c.mode == "open_loop"
    sig = m.signal
    if sig in ("x", "y", "position_error"):
        return ("open-loop drift: positions integrate every speed and yaw difference" if open_loop else
                "position at equal time also counts lag along the path; the path error is judged")
    if sig == "path_error":
        return "open-loop drift, no driver correcting it; judged in closed loop"
    if sig == "psi":
        return ("open-loop drift: the integral of the yaw rate, which is judged" if open_loop else
                "follows from the path and the yaw rate, which are judged")
    if sig.endswith("_correlation"):
        load = sig[: -len("_correlation")]
        return (f"shape of the load transfer only; {load} in N is judged" + _load_variation_note(c, load, case))
    return "the case's thresholds.json gives no bound for it in this mode"


def _load_variation_note(c: Comparison, load: str, case) -> str:
    if case is None or not len(c.time) or load not in c.simulated:
        return ""
    ref = case.reference
    r_ref = np.interp(c.time, ref.time, ref[load])
    return (f" (the reference's load varies by {np.std(r_ref):.0f} N std, the FMU's by "
            f"{np.std(c.simulated[load]):.0f} N)")


def weak_correlation_note(case, comparisons: Sequence[Comparison], below: float = 0.9) -> str:
    """A paragraph explaining load correlations under `below` where they occur (empty if none)."""
    weak = [(c, m) for c in comparisons for m in c.metrics
            if m.signal.endswith("_correlation") and m.correlation is not None and math.isfinite(m.correlation)
            and m.correlation < below]
    if not weak:
        return ""
    ref = case.reference
    parts = []
    for c, m in weak:
        load = m.signal[: -len("_correlation")]
        r_ref = np.interp(c.time, ref.time, ref[load])
        err = c.metric(load)
        parts.append(f"{load.replace('_', ' ')} {c.mode.replace('_', ' ')} r = {m.correlation:.2f} "
                     f"(reference varies by {np.std(r_ref):.0f} N std, FMU by {np.std(c.simulated[load]):.0f} N; "
                     f"error RMS {err.rms_error:.0f} N, max {err.max_error:.0f} N)")
    return ("<p><b>Weak load correlations</b>: " + esc("; ".join(parts)) + ". " + esc(
        "Here the axle loads barely vary: the speed is nearly constant, so there is little longitudinal load "
        "transfer to follow, and what the reference shows is mostly its suspension at work (roll-pitch coupling, "
        "body motion on the springs) which a rigid LT-CAR does not have. A correlation of small fluctuations says "
        "little; the load errors in newtons are small and are what is judged.") + "</p>")


def metrics_table_html(comparisons: Sequence[Comparison], case=None) -> str:
    """One row per signal, the modes side by side: RMS / max error (where the maximum is), the bound, the
    verdict; an informational cell says why it is not judged."""
    cls = {True: "pass", False: "fail", None: "na"}
    head = ['<th class="l" rowspan="2">signal</th><th class="l" rowspan="2">unit</th>']
    head += [f'<th colspan="3">{esc(c.mode.replace("_", " "))}</th>' for c in comparisons]
    sub = "".join('<th>RMS / max error<br><span class="small">max at t, station</span></th><th>bound</th>'
                  '<th class="l">result</th>' for _ in comparisons)
    rows = ["<table><tr>" + "".join(head) + "</tr><tr>" + sub + "</tr>"]
    signals = list(dict.fromkeys(m.signal for c in comparisons for m in c.metrics))
    for sig in signals:
        unit = "1" if sig.endswith("_correlation") else SIGNAL_UNITS.get(sig, "")
        cells = [f'<td class="l">{esc(sig)}</td><td class="l">{esc(unit)}</td>']
        for c in comparisons:
            try:
                m = c.metric(sig)
            except KeyError:
                cells.append("<td></td><td></td><td></td>")
                continue
            if sig.endswith("_correlation"):
                value = f"r = {_corr(m.correlation)}"
            else:
                value = f"{_num(m.rms_error, 3)} / {_num(m.max_error, 3)}"
                if m.max_time is not None and sig != "time_not_simulated":
                    value += f'<br><span class="small at">{m.max_time:.2f} s, {m.max_station:.0f} m</span>'
            if m.passed is None:
                verdict = f'<span class="small">informational: {esc(informational_reason(c, m, case))}</span>'
            else:
                verdict = {True: "pass", False: "FAIL"}[m.passed]
            k = cls[m.passed]
            cells.append(f'<td class="{k}">{value}</td><td class="{k}">{esc(m.threshold_text.replace(" <= ", " ≤ "))}</td>'
                         f'<td class="l {k}">{verdict}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    rows.append("</table>")
    return "".join(rows)


def validation_sections(cases, traces: Mapping[str, Mapping[str, object]],
                        comparisons: Sequence[Comparison], identity: Mapping[str, object],
                        parameters_by_case: Mapping[str, Mapping[str, object]],
                        notes_by_case: Mapping[str, str] | None = None, units: Mapping[str, str] | None = None,
                        figures: Mapping[str, list] | None = None, figure_kind: str = "png") -> list[Section]:
    sections: list[Section] = []
    n_pass = sum(1 for c in comparisons for m in c.metrics if m.passed)
    n_fail = sum(1 for c in comparisons for m in c.metrics if m.passed is False)
    n_na = sum(1 for c in comparisons for m in c.metrics if m.passed is None)
    summary = tested_against_html(cases, comparisons, identity, parameters_by_case)
    summary += (f"<h3>Key errors</h3><p>{len(comparisons)} runs of {len(cases)} case(s): {n_pass} metrics judged and "
                f"passed, {n_fail} failed, {n_na} informational (each with its reason in the case's table). Errors "
                f"are FMU minus reference at the reference's sample times.</p>")
    sections.append(Section("Validation summary", summary + key_metrics_table_html(comparisons)))
    by_case = {}
    for c in comparisons:
        by_case.setdefault(c.case, {})[c.mode] = c
    for case in cases:
        html = ""
        if notes_by_case and notes_by_case.get(case.name):
            html += f"<p>{esc(notes_by_case[case.name])}</p>"
        cmp = by_case.get(case.name, {})
        html += weak_correlation_note(case, list(cmp.values()))
        html += metrics_table_html(list(cmp.values()), case)
        if case.thresholds.notes:
            html += f"<p class=\"small\">Thresholds: {esc(case.thresholds.notes)}</p>"
        figs = (figures or {}).get(case.name)
        if figs is None:
            figs = case_figures_for(case, traces.get(case.name, {}), cmp, figure_kind)
        sections.append(Section(f"Case {case.name}", html, list(figs)))
    ident = identity_html(identity) + "<h3>Parameters given to the FMU</h3>" + parameters_html(parameters_by_case, units)
    prov = []
    for case in cases:
        text = case.readme.strip() or "(the case has no ReadMe.md)"
        prov.append(f"<details><summary>{esc(case.name)}: {esc(case.directory)}</summary><pre>{esc(text)}</pre>"
                    "</details>")
    ident += "<h3>Reference provenance (each case's ReadMe.md)</h3>" + "".join(prov)
    sections.append(Section("What was tested", ident))
    return sections

"""Self-contained HTML reports: every plot an inline base64 PNG, no script, no network.

Any module can contribute a section: build a `Report` and call

    report.add_section("Equilibrium manifold", html="<p>...</p>", images=[fig, ("caption", png_bytes)])

images are matplotlib figures (rendered and closed here), PNG bytes, or (caption, figure-or-bytes)
pairs. `Report.write(path)` writes the file atomically (temporary file + os.replace), so an existing
report is replaced whole or not at all.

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

ImageLike = Union[bytes, "matplotlib.figure.Figure"]  # noqa: F821 - a string annotation; matplotlib loads lazily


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
td.l,th.l{text-align:left}
.pass{background:#d9f2d9} .fail{background:#f8d0d0;font-weight:bold} .na{color:#888}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #ddd} figcaption{font-size:.85em;color:#555}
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


def img_tag(png: bytes, alt: str = "") -> str:
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


@dataclass
class Section:
    title: str
    html: str = ""
    images: list[tuple[str, bytes]] = field(default_factory=list)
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
            pngs.append((caption, img if isinstance(img, (bytes, bytearray)) else figure_png(img)))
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
                parts.append(f"<figure>{img_tag(png, caption or s.title)}"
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


def metrics_table_html(comparisons: Sequence[Comparison]) -> str:
    header = ["case", "mode", "signal", "unit", "RMS error", "max error", "max at t [s]", "at station [m]",
              "threshold", "result"]
    rows, classes = [], []
    for c in comparisons:
        for m in c.metrics:
            if m.signal.endswith("_correlation"):
                rms = f"r = {_corr(m.correlation)}"
                mx = ""
                unit = "1"
            else:
                rms, mx, unit = _num(m.rms_error), _num(m.max_error), SIGNAL_UNITS.get(m.signal, "")
            verdict = {True: "pass", False: "FAIL", None: "not judged"}[m.passed]
            classes.append({True: "pass", False: "fail", None: "na"}[m.passed])
            where_t = "" if m.max_time is None else f"{m.max_time:.2f}"
            where_s = "" if m.max_station is None else f"{m.max_station:.1f}"
            rows.append([esc(c.case), esc(c.mode), esc(m.signal), esc(unit), rms, mx, where_t, where_s,
                         esc(m.threshold_text), verdict])
    return table_html(header, rows, left=4, row_classes=classes)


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


# -- the validation sections

def identity_html(identity: Mapping[str, object]) -> str:
    rows = [[esc(k), f"<code>{esc(v)}</code>"] for k, v in identity.items()]
    return table_html(["item", "value"], rows, left=2)


def parameters_html(parameters_by_case: Mapping[str, Mapping[str, object]]) -> str:
    """One table of the parameters given to the FMU, a column per distinct parameter set."""
    sets: list[tuple[list[str], Mapping[str, object]]] = []
    for case, params in parameters_by_case.items():
        for names, p in sets:
            if dict(p) == dict(params):
                names.append(case)
                break
        else:
            sets.append(([case], params))
    keys = sorted({k for _, p in sets for k in p})
    header = ["parameter"] + [", ".join(n) for n, _ in sets]
    rows = [[esc(k)] + [esc(p.get(k, "(FMU default)")) for _, p in sets] for k in keys]
    return table_html(header, rows, left=1)


def validation_sections(cases, traces: Mapping[str, Mapping[str, object]],
                        comparisons: Sequence[Comparison], identity: Mapping[str, object],
                        parameters_by_case: Mapping[str, Mapping[str, object]],
                        notes_by_case: Mapping[str, str] | None = None) -> list[Section]:
    sections: list[Section] = []
    n_pass = sum(1 for c in comparisons for m in c.metrics if m.passed)
    n_fail = sum(1 for c in comparisons for m in c.metrics if m.passed is False)
    n_na = sum(1 for c in comparisons for m in c.metrics if m.passed is None)
    summary = (f"<p>{len(comparisons)} runs of {len(cases)} case(s): {n_pass} metrics passed, {n_fail} failed, "
               f"{n_na} without a threshold. Errors are FMU minus reference at the reference's sample times; "
               f"each case's section below has the full table and the plots.</p>")
    sections.append(Section("Validation summary", summary + key_metrics_table_html(comparisons)))
    by_case = {}
    for c in comparisons:
        by_case.setdefault(c.case, {})[c.mode] = c
    for case in cases:
        html = ""
        if notes_by_case and notes_by_case.get(case.name):
            html += f"<p>{esc(notes_by_case[case.name])}</p>"
        if case.thresholds.notes:
            html += f"<p class=\"small\">Thresholds: {esc(case.thresholds.notes)}</p>"
        cmp = by_case.get(case.name, {})
        html += metrics_table_html(list(cmp.values()))
        sections.append(Section(f"Case {case.name}", html, case_figures(case, traces.get(case.name, {}), cmp)))
    ident = identity_html(identity) + "<h3>Parameters given to the FMU</h3>" + parameters_html(parameters_by_case)
    prov = []
    for case in cases:
        text = case.readme.strip() or "(the case has no ReadMe.md)"
        prov.append(f"<details><summary>{esc(case.name)}: {esc(case.directory)}</summary><pre>{esc(text)}</pre>"
                    "</details>")
    ident += "<h3>Reference provenance (each case's ReadMe.md)</h3>" + "".join(prov)
    sections.append(Section("What was tested", ident))
    return sections

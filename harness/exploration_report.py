"""Plots (Fig. 6 / Fig. 7 of the paper) and the report section of the exploration studies
(harness.exploration_studies)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from harness.exploration import station_range_text


def _fmt(v, digits=3):
    return "-" if v is None else (f"{v:.{digits}g}" if isinstance(v, float) else str(v))


def _weights_text(w: dict) -> str:
    """The cost weights in words: each state's and input's weight (from the study's summary.json)."""
    def pairs(names, values):
        return ", ".join(f"{n} {float(v):g}" for n, v in zip(names, values))
    try:
        return (f"cost weights on the state errors (Q, also the final cost): {pairs(w['states'], w['Q_diag'])}; "
                f"on the inputs (R): {pairs(w['inputs'], w['R_diag'])}; the regulator of the projection "
                f"(Q_r, R_r): {pairs(w['states'], w['regulator_Q_diag'])}; {pairs(w['inputs'], w['regulator_R_diag'])}")
    except (KeyError, TypeError):
        return "cost weights: " + json.dumps(w)


def check_explore_folder(out_dir: str | Path) -> None:
    """An `explore ... --out DIR` folder that report_section can read, checked before any long run:
    FileNotFoundError / ValueError naming the folder otherwise (e.g. a manifold's output folder)."""
    path = Path(out_dir) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{out_dir}: no summary.json (write it with `python -m harness explore ... --out "
                                f"{out_dir}`)")
    try:
        s = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable JSON summary ({exc})") from None
    study = s.get("study") if isinstance(s, dict) else None
    if not (isinstance(study, str) and ("Algorithm 4" in study or "Algorithm 5" in study) and "car" in s):
        raise ValueError(f"{path}: not the summary of an `explore chicane|track` run (no PRONTO study in it): "
                         "give the --out folder of an explore run")


def report_section(out_dir: str | Path):
    """A validation-report section (harness.report.Section) from an `explore` output folder: the
    iteration counts and error figures of summary.json and the Fig. 6 / Fig. 7 plot."""
    from harness.report import Section, compact_png, esc, table_html
    out_dir = Path(out_dir)
    s = json.loads((out_dir / "summary.json").read_text())
    rows, parts = [], []
    own = bool(s.get("own_references"))   # explore chicane --cases: a user's references, not the chicane family
    if "steps" in s:   # chicane
        title = (f"Trajectory exploration: your references ({esc(', '.join(e['name'] for e in s['steps']))}), PRONTO "
                 f"(Algorithm 4), car {s['car']}" if own else
                 f"Trajectory exploration: chicane, PRONTO (Algorithm 4), car {s['car']}")
        for e in s["steps"]:
            er = e["errors"]
            rows.append([e["name"], e["iterations"], "yes" if e["converged"] else "NO", e["full_steps"],
                         e["first_order_fallbacks"], _fmt(e["final_cost"], 4), _fmt(er["max_path_error_m"]),
                         _fmt(er["max_v_x_error_m_s"]), _fmt(er["max_v_y_error_m_s"]),
                         _fmt(er.get("rms_load_front_error_N"), 3), _fmt(er.get("load_front_correlation"), 3)])
        parts.append(table_html(["step", "iterations", "converged", "full steps", "first-order", "cost",
                                 "max path error [m]", "max v_x error [m/s]", "max v_y error [m/s]",
                                 "RMS front load error [N]", "front load corr."], rows))
        against = ("Errors against each step's own reference, the continuation going through them in the order "
                   "given" if own else "Errors against each step's reference (the last row: the 100 % one; the paper "
                   "reports &lt; 0.2 m, 0.36 m/s, 0.22 m/s against Adams)")
        parts.append(f'<p class="small">{against}. Inputs {esc(", ".join(s["inputs"]))}; '
                     f'{esc(_weights_text(s["weights"]))}.</p>')
        png = out_dir / "fig6_chicane.png"
        caption = ("The LT-CAR trajectory PRONTO finds for the last reference (path, path error, speeds, inputs and "
                   "axle loads; grey: the earlier steps of the continuation)" if own else
                   "Fig. 6 of the paper, the chicane: the LT-CAR trajectory PRONTO finds for the full-speed reference "
                   "(path, path error, speeds, inputs and axle loads; grey: the earlier steps of the continuation in speed)")
    else:              # track
        title = f"Trajectory exploration: circuit at constant speed, PRONTO (Algorithm 5), car {s['car']}"
        for variant in s.get("variants") or [v for v in ("lt_car", "lt2_car", "bicycle") if v in s]:
            for e in s.get(variant, []):
                f = e["figures"]
                rows.append([variant, e["name"], e["iterations"], "yes" if e["converged"] else "NO", e["full_steps"],
                             e["first_order_fallbacks"], _fmt(e["final_cost"], 4), _fmt(f["max_path_error_m"]),
                             _fmt(f["min_speed_m_s"], 4), _fmt(f["min_speed_station_m"], 4),
                             _fmt(f["max_abs_side_slip_deg"])])
        parts.append(table_html(["model", "step", "iterations", "converged", "full steps", "first-order", "cost",
                                 "max path error [m]", "min speed [m/s]", "at station [m]", "max |side slip| [deg]"],
                                rows, left=2))
        parts.append(f'<p class="small">{esc(s["track"])}; lap from station {s["start_station_m"]:g} m, dt '
                     f'{s["dt"]:g} s; desired: LT2-CAR quasi-static curves, their largest lateral accelerations '
                     + esc(", ".join(f"{k} {float(v):.2f} m/s^2" for k, v in s["desired_max_a_lat_m_s2"].items()))
                     + (f'; {esc(_weights_text(s["weights"]))}' if "weights" in s else "") + '.</p>')
        parts += _track_parts(s)
        png = out_dir / "fig7_track.png"
        corner = "the tightest corner" if "corner_window_m" in s else "the last corner"
        caption = ("Fig. 7 of the paper, the circuit at constant speed: the desired curves (LT2-CAR quasi-static), the "
                   f"LT-CAR and bicycle-model trajectories PRONTO finds, and their errors along the lap ({corner} "
                   "in detail)")
    images = [(caption, compact_png(png.read_bytes()))] if png.is_file() else []
    extra_png = [("track_overview.png", "The last continuation step's lap from above (track limits where the "
                                        "centreline gives widths), speed and lateral acceleration along the lap with "
                                        "the fold's a_lat (the largest steady-state lateral acceleration), and where "
                                        "the LT-CAR is slower than the bicycle model"),
                 ("centerline.png", "The centreline: given points, smoothed path and track edges, the LT-CAR's last "
                                    "trajectory; curvature against station (judge the smoothing here)")]
    images += [(cap, compact_png((out_dir / name).read_bytes())) for name, cap in extra_png
               if "steps" not in s and (out_dir / name).is_file()]
    return Section(title=title, html="".join(parts), images=images)



def _directions_text(directions) -> str:
    """'second-order 5, first-order 2' from one step's list of search directions."""
    counts: dict[str, int] = {}
    for d in directions or []:
        counts[d] = counts.get(d, 0) + 1
    return ", ".join(f"{d} {n}" for d, n in counts.items()) or "-"


def _track_parts(s: dict) -> list[str]:
    """The circuit study's extra tables: centreline, track limits, where the LT-CAR is slower than the
    bicycle model, and the iteration table of every continuation step."""
    from harness.report import esc, table_html
    parts = []
    if "centerline_lines" in s:
        parts.append('<p class="small">Centreline: ' + "<br>".join(esc(x) for x in s["centerline_lines"])
                     + f'<br>figures of the tightest corner: stations {s["corner_window_m"][0]:.1f}-'
                     f'{s["corner_window_m"][1]:.1f} m</p>')
    variants = s.get("variants") or [v for v in ("lt_car", "lt2_car", "bicycle") if v in s]   # as run
    rows = []
    for variant in variants:
        for e in s.get(variant, []):
            lim = e.get("track_limits")
            if lim is None:
                continue
            where = "; ".join(f'{station_range_text(x["station_start_m"], x["station_end_m"])} ({x["side"]}, '
                              f'{x["max_excursion_m"]:.2f} m)' for x in lim["excursions"][:6])
            if len(lim["excursions"]) > 6:
                where += f"; ... ({len(lim['excursions'])} in all)"
            rows.append([variant, e["name"], "yes" if lim["within"] else "NO", _fmt(lim["min_margin_m"]),
                         _fmt(lim["station_of_min_margin_m"], 5), where or "-"])
    if rows:
        parts.append(f'<h4>Track limits (car half width {_fmt(s.get("half_width_m"))} m)</h4>')
        parts.append(table_html(["model", "step", "within the track", "smallest margin [m]", "at station [m]",
                                 "outside at stations (side, furthest)"], rows, left=2))
    slower = s.get("lt_car_slower")
    if slower:
        rows = []
        for d in slower:
            ranges = "; ".join(f'{station_range_text(r["station_start_m"], r["station_end_m"])} (max {r["max_deficit_m_s"]:.2f} '
                               f'm/s at {r["station_of_max_m"]:.0f} m)' for r in d["ranges"][:8])
            if len(d["ranges"]) > 8:
                ranges += f"; ... ({len(d['ranges'])} in all)"
            rows.append([d["name"], _fmt(d["max_deficit_m_s"]), _fmt(d["station_of_max_deficit_m"], 5), ranges or "none"])
        parts.append(f"<h4>Where the LT-CAR is slower than the bicycle model (by more than "
                     f"{slower[0]['threshold_m_s']:g} m/s, at the same station)</h4>")
        parts.append(table_html(["step", "max deficit [m/s]", "at station [m]", "station ranges"], rows, left=1))
    for variant in variants:
        rows = [[e["name"], e["iterations"], "yes" if e["converged"] else f"NO ({e.get('status')})",
                 _directions_text((e.get("directions") or [])[:e["iterations"]]), _fmt(e["final_cost"], 5),
                 f'{e["seconds"]:.0f}']
                for e in s.get(variant, [])]
        if rows:
            parts.append(f"<h4>Iterations, {esc(variant)}</h4>")
            parts.append(table_html(["step", "iterations", "converged", "directions of the iterations", "final cost",
                                     "seconds"],
                                    rows, left=1))
    return parts


def plot_track_overview(path_png: Path, path, track, results, a_lat: dict, s0: float, folds: dict,
                        slower: list | None, half_width: float, window: tuple[float, float],
                        corner_label: str = "tightest corner", margin: float = 40.0) -> None:
    """The last continuation step, over the whole lap and in the corner `window` (stations [lo, hi] on the
    path, lo > hi when it wraps past 0; `margin` metres either side): (a) the lap and (b) the corner from
    above (track edges where `track` has widths, marks where a trajectory leaves them); speed (c, e) and
    |lateral acceleration| (d, f) along the station with the fold's a_lat of each model (`folds`: variant ->
    the fold's a_lat at that speed, or None); (g, h) the bicycle model's speed minus the LT-CAR's at the same
    station, the ranges of `slower` (harness.exploration.speed_deficit) shaded.
    `a_lat`: (variant, curve name) -> (stations continuous over the lap, a_y) of each optimum."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.centerline import track_limits
    from harness.exploration import speed
    styles = {"lt_car": ("g-", "LT-CAR", "tab:green"), "bicycle": ("r-.", "bicycle", "tab:red")}
    L = path.length
    lo, hi = window
    if path.closed:                      # the window on this lap's continuous stations
        lo = lo + L * (lo < s0)
        hi = hi + L * (hi < lo)
    zlo, zhi = lo - margin, hi + margin

    def zoom(st):
        return (st >= zlo) & (st <= zhi)

    fig, ax = plt.subplots(4, 2, figsize=(13, 17))
    widths = track is not None and track.has_widths
    sp = np.arange(zlo, zhi, max(float(path.s[1] - path.s[0]), 0.1))
    zx, zy = path.position_at(sp)
    for a, where in ((ax[0, 0], None), (ax[0, 1], sp)):
        if widths:
            right, left = track.edges()
            if where is not None:
                ws = np.mod(where, L) if path.closed else np.clip(where, 0, L)
                right = np.column_stack([np.interp(ws, path.s, right[:, 0]), np.interp(ws, path.s, right[:, 1])])
                left = np.column_stack([np.interp(ws, path.s, left[:, 0]), np.interp(ws, path.s, left[:, 1])])
            a.plot(right[:, 1], right[:, 0], color="0.4", lw=0.7, label="track edges")
            a.plot(left[:, 1], left[:, 0], color="0.4", lw=0.7)
        if where is None:
            a.plot(path.y, path.x, "b--", lw=0.6, label="centreline" if track is not None else "desired path")
            a.plot(zy, zx, color="tab:orange", lw=3, alpha=0.4, label=corner_label)
        else:
            a.plot(zy, zx, "b--", lw=0.6, label="centreline" if track is not None else "desired path")
    c, d = None, (slower[-1] if slower else None)
    deficit = None
    for variant, steps in results.items():
        sty, lab, col = styles.get(variant, ("k-", variant, "k"))
        s = steps[-1]
        c = s.curve
        X = s.result.traj.X
        stn, ay = a_lat[(variant, s.curve.name)]
        z = zoom(stn)
        ax[0, 0].plot(X[:, 1], X[:, 0], sty, lw=0.8, label=lab)
        ax[0, 1].plot(X[z, 1], X[z, 0], sty, lw=0.9, label=lab)
        if widths:
            o = track_limits(track, X, half_width, s0=s0).excursion > 0
            if o.any():
                for a, sel in ((ax[0, 0], o), (ax[0, 1], o & z)):
                    a.plot(X[sel, 1], X[sel, 0], "x", color=col, ms=4, label=f"{lab} outside the track")
        v = speed(X)
        fold = folds.get(variant)
        for a_v, a_a, sel in ((ax[1, 0], ax[1, 1], slice(None)), (ax[2, 0], ax[2, 1], z)):
            a_v.plot(stn[sel], v[sel], sty, lw=0.8, label=lab)
            a_a.plot(stn[sel], np.abs(ay[sel]), sty, lw=0.8, label=f"{lab} |a_y|")
            if fold is not None:
                a_a.axhline(fold, color=col, ls=":", lw=1.0, label=f"{lab} fold a_lat {fold:.2f} m/s^2")
    if d is not None and "lt_car" in results and "bicycle" in results:
        lt = results["lt_car"][-1]
        bic = next((b for b in results["bicycle"] if b.curve.name == d["name"]), None)
        if bic is not None:
            st_l, _ = a_lat[("lt_car", lt.curve.name)]
            st_b, _ = a_lat[("bicycle", bic.curve.name)]
            deficit = np.interp(st_l, np.maximum.accumulate(st_b), speed(bic.result.traj.X)) - speed(lt.result.traj.X)
    if c is not None:
        zc = zoom(c.station)
        for a_v, a_a, sel in ((ax[1, 0], ax[1, 1], slice(None)), (ax[2, 0], ax[2, 1], zc)):
            a_v.plot(c.station[sel], np.hypot(c.xd[sel, 3], c.xd[sel, 4]), "b--", lw=0.7, label="desired")
            a_a.plot(c.station[sel], np.abs(c.extra["a_lat"][sel]), "b--", lw=0.7, label="desired v^2 sigma")
    if deficit is not None:
        for a, sel in ((ax[3, 0], slice(None)), (ax[3, 1], zoom(st_l))):
            a.plot(st_l[sel], deficit[sel], "k-", lw=0.8)
            a.axhline(d["threshold_m_s"], color="0.5", ls=":", lw=0.8)
            for r in d["ranges"]:
                r_lo, r_hi = r["station_start_m"], r["station_end_m"]
                if path.closed:
                    r_lo, r_hi = r_lo + L * (r_lo < s0), r_hi + L * (r_hi < s0)
                a.axvspan(r_lo, r_hi, color="0.85")
        text = (f"bicycle minus LT-CAR speed [m/s] at {d['name']}: max {d['max_deficit_m_s']:.2f} m/s at "
                f"{d['station_of_max_deficit_m']:.0f} m (shaded: > {d['threshold_m_s']:g} m/s)")
    else:
        text = "speed deficit: needs both the LT-CAR and the bicycle model at the same speed"
    titles = {(0, 0): "(a) the lap from above" + (f" (edges; car half width {half_width:g} m)" if widths else ""),
              (0, 1): f"(b) the {corner_label} from above", (1, 0): "(c) speed [m/s]",
              (1, 1): "(d) |lateral acceleration| [m/s^2] (dotted: the fold's a_lat)",
              (2, 0): f"(e) speed [m/s], {corner_label}", (2, 1): f"(f) |lateral acceleration| [m/s^2], {corner_label}",
              (3, 0): f"(g) {text}", (3, 1): f"(h) the same, {corner_label}"}
    for (i, j), title in titles.items():
        a = ax[i, j]
        a.set_title(title, fontsize=9 if i == 3 else 10)
        if i == 0:
            a.set_aspect("equal", adjustable="datalim")
            a.set_xlabel("east [m]")
            a.set_ylabel("north [m]")
        else:
            a.set_xlabel(f"station [m] (continuous over the lap: past {L:.0f} m, {L:.0f} m less on the track)"
                         if path.closed else "station [m]", fontsize=8)
            if j == 0 or i == 3:
                a.axvspan(lo, hi, color="tab:orange", alpha=0.08)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    fig.suptitle(f"Circuit at {c.extra['v'][0]:g} m/s: LT-CAR and bicycle optima" if c is not None else "Circuit")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.98))
    fig.savefig(path_png, dpi=65)   # 13 x 17 in: 845 px wide, the report's column
    plt.close(fig)


def plot_chicane(path: Path, model, steps) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.exploration import full_inputs, polyline_distance
    s = steps[-1]
    X, U, c = s.result.traj.X, s.result.traj.U, s.curve
    loads = model.outputs(X, np.vstack([U, U[-1:]]), ["load_front", "load_rear"])
    Uf = full_inputs(np.vstack([U, U[-1:]]), model.input_names)
    fig, ax = plt.subplots(3, 2, figsize=(11, 10))
    ax[0, 0].plot(c.xd[:, 1], c.xd[:, 0], "b--", label="reference")
    ax[0, 0].plot(X[:, 1], X[:, 0], "g-", label="LT-CAR optimum")
    for o in steps[:-1]:
        ax[0, 0].plot(o.result.traj.X[:, 1], o.result.traj.X[:, 0], ":", color="0.6", lw=0.8)
    ax[0, 0].set_xlabel("y (east) [m]")
    ax[0, 0].set_ylabel("x (north) [m]")
    ax[0, 0].legend()
    ax[0, 0].set_title("(a) path")
    ax[0, 1].plot(c.t, polyline_distance(X[:, 0], X[:, 1], c.xd[:, 0], c.xd[:, 1]), "g-")
    ax[0, 1].set_title("(b) path error [m]")
    ax[1, 0].plot(c.t, c.xd[:, 3], "b--", label="reference")
    ax[1, 0].plot(c.t, X[:, 3], "g-", label="LT-CAR")
    ax[1, 0].set_title("(c) v_x [m/s]")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(c.t, c.xd[:, 4], "b--", c.t, X[:, 4], "g-")
    ax[1, 1].set_title("(d) v_y [m/s]")
    ax[2, 0].plot(c.t, np.degrees(Uf[:, 0]), "g-", label="delta [deg]")
    ax[2, 0].plot(c.t, 100 * Uf[:, 1], "m-", lw=0.8, label="kappa_front [%]")
    ax[2, 0].plot(c.t, 100 * Uf[:, 2], "c-", lw=0.8, label="kappa_rear [%]")
    ax[2, 0].set_title("(e) inputs")
    ax[2, 0].legend(fontsize=7)
    if "load_front" in c.extra:
        ax[2, 1].plot(c.t, c.extra["load_front"], "b--", c.t, c.extra["load_rear"], "r--")
    ax[2, 1].plot(c.t, loads[:, 0], "b-", label="front")
    ax[2, 1].plot(c.t, loads[:, 1], "r-", label="rear")
    ax[2, 1].set_title("(f) axle loads [N] (dashed: reference)")
    ax[2, 1].legend(fontsize=7)
    for a in ax.flat[1:]:
        a.set_xlabel("t [s]")
    fig.suptitle(f"{c.name}: LT-CAR optimum (PRONTO) vs reference (grey: earlier continuation steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)



def plot_track(path_png: Path, path, curves, results, radius, s0, kappa_col: int,
               window: tuple[float, float] | None = None, corner_label: str = "last corner") -> None:
    """Fig. 7: the last continuation step's trajectories; the corner panels show `window` (stations
    [lo, hi] on the path, default the circuit's last corner, harness.exploration.last_corner_window)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.exploration import last_corner_window, side_slip, speed
    styles = {"lt_car": ("g-", "LT-CAR"), "bicycle": ("r-.", "bicycle")}
    c = curves[-1]
    lo, hi = last_corner_window(path) if window is None else window
    if path.closed:
        lo = lo + path.length * (lo < s0)                                # stations of this lap
        hi = hi + path.length * (hi < lo)
    fig, ax = plt.subplots(3, 2, figsize=(12, 12))
    ax[0, 0].plot(path.y, path.x, "b--", lw=0.8, label="desired path")
    for variant, steps in results.items():
        st, lab = styles.get(variant, ("k-", variant))
        X = steps[-1].result.traj.X
        ax[0, 0].plot(X[:, 1], X[:, 0], st, lw=0.8, label=lab)
    ax[0, 0].set_aspect("equal")
    ax[0, 0].legend(fontsize=7)
    ax[0, 0].set_title("(a) path (x north, y east)")
    # inset: 60 m of the last corner around the LT-CAR's slowest point, where the paths part most
    ref = results.get("lt_car", next(iter(results.values())))[-1]
    k_slow = int(np.argmin(np.where((ref.curve.station >= lo) & (ref.curve.station <= hi),
                                    speed(ref.result.traj.X), np.inf)))
    sel_in = np.abs(c.station - ref.curve.station[k_slow]) < 30.0
    ins = ax[0, 0].inset_axes([0.52, 0.06, 0.45, 0.45])
    ins.plot(c.xd[sel_in, 1], c.xd[sel_in, 0], "b--", lw=0.8)
    for variant, steps in results.items():   # a variant whose continuation stopped early has its own grid
        X = steps[-1].result.traj.X
        mine = np.abs(steps[-1].curve.station - ref.curve.station[k_slow]) < 30.0
        ins.plot(X[mine, 1], X[mine, 0], styles.get(variant, ("k-",))[0], lw=0.8)
    ins.set_aspect("equal")
    ins.set_xticks([])
    ins.set_yticks([])
    ins.set_title(f"{corner_label}, 60 m around the LT-CAR's slowest point", fontsize=6)
    sel = (c.station >= lo - 60) & (c.station <= hi + 60)
    for variant, steps in results.items():
        st, lab = styles.get(variant, ("k-", variant))
        s = steps[-1]
        X = s.result.traj.X
        sel_s = (s.curve.station >= lo - 60) & (s.curve.station <= hi + 60)
        _, off = path.project_many(X[:, 0], X[:, 1], s0=s0)
        from harness.exploration import full_inputs
        U = full_inputs(np.vstack([s.result.traj.U, s.result.traj.U[-1:]]), s.input_names)
        ax[0, 1].plot(s.curve.station, off, st, lw=0.8, label=lab)
        ax[1, 0].plot(s.curve.station, speed(X), st, lw=0.8, label=lab)
        ax[1, 1].plot(s.curve.station[sel_s], np.degrees(side_slip(X))[sel_s], st, lw=0.8, label=lab)
        ax[2, 0].plot(s.curve.station[sel_s], np.degrees(U[sel_s, 0]), st, lw=0.8, label=lab)
        ax[2, 1].plot(s.curve.station[sel_s], U[sel_s, kappa_col], st, lw=0.8, label=lab)
        if variant == "lt_car":   # temporary optima (the paper shows 21 and 23 m/s) in the path error
            for o in steps[:-1]:
                if o.curve.name in ("track_21", "track_23"):
                    _, o_off = path.project_many(o.result.traj.X[:, 0], o.result.traj.X[:, 1], s0=s0)
                    ax[0, 1].plot(o.curve.station, o_off, ":", color="0.55",
                                  lw=0.8, label=f"LT-CAR {o.curve.name[6:]} m/s")
    ax[1, 0].plot(c.station, np.hypot(c.xd[:, 3], c.xd[:, 4]), "b--", lw=0.8, label="desired")
    ax[1, 0].set_ylim(min(speed(st_.result.traj.X).min() for st_ in (v[-1] for v in results.values())) - 0.2,
                      max(speed(st_.result.traj.X).max() for st_ in (v[-1] for v in results.values())) + 0.2)
    ax[1, 1].plot(c.station[sel], np.degrees(np.arctan2(c.xd[sel, 4], c.xd[sel, 3])), "b--", lw=0.8, label="desired")
    ax[2, 0].plot(c.station[sel], np.degrees(c.ud[sel, 0]), "b--", lw=0.8, label="desired")
    ax[2, 1].plot(c.station[sel], c.ud[sel, kappa_col], "b--", lw=0.8, label="desired")
    for a in (ax[0, 1], ax[1, 0]):
        a.axvspan(lo, hi, color="0.9")
    for a, t in zip(ax.flat[1:], (f"(b) path error [m] (shaded: {corner_label})", "(c) speed [m/s]",
                                  f"(d) side slip [deg], {corner_label}", f"(e) steering [deg], {corner_label}",
                                  f"(f) driven-axle longitudinal slip, {corner_label}")):
        a.set_title(t)
        a.set_xlabel("desired station [m]")
        a.legend(fontsize=7)
    fig.suptitle(f"Circuit at {c.extra['v'][0]:g} m/s: desired (LT2-CAR quasi-static), LT-CAR and bicycle optima")
    fig.tight_layout()
    fig.savefig(path_png, dpi=75)
    plt.close(fig)

"""Plots (Fig. 6 / Fig. 7 of the paper) and the report section of the exploration studies
(harness.exploration_studies)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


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


def report_section(out_dir: str | Path):
    """A validation-report section (harness.report.Section) from an `explore` output folder: the
    iteration counts and error figures of summary.json and the Fig. 6 / Fig. 7 plot."""
    from harness.report import Section, compact_png, esc, table_html
    out_dir = Path(out_dir)
    s = json.loads((out_dir / "summary.json").read_text())
    rows, parts = [], []
    if "steps" in s:   # chicane
        title = f"Trajectory exploration: chicane, PRONTO (Algorithm 4), car {s['car']}"
        for e in s["steps"]:
            er = e["errors"]
            rows.append([e["name"], e["iterations"], "yes" if e["converged"] else "NO", e["full_steps"],
                         e["first_order_fallbacks"], _fmt(e["final_cost"], 4), _fmt(er["max_path_error_m"]),
                         _fmt(er["max_v_x_error_m_s"]), _fmt(er["max_v_y_error_m_s"]),
                         _fmt(er.get("rms_load_front_error_N"), 3), _fmt(er.get("load_front_correlation"), 3)])
        parts.append(table_html(["step", "iterations", "converged", "full steps", "first-order", "cost",
                                 "max path error [m]", "max v_x error [m/s]", "max v_y error [m/s]",
                                 "RMS front load error [N]", "front load corr."], rows))
        parts.append(f'<p class="small">Errors against each step\'s reference (the last row: the 100 % one; the paper '
                     f'reports &lt; 0.2 m, 0.36 m/s, 0.22 m/s against Adams). Inputs {esc(", ".join(s["inputs"]))}; '
                     f'{esc(_weights_text(s["weights"]))}.</p>')
        png = out_dir / "fig6_chicane.png"
        caption = ("Fig. 6 of the paper, the chicane: the LT-CAR trajectory PRONTO finds for the full-speed reference "
                   "(path, path error, speeds, inputs and axle loads; grey: the earlier steps of the continuation in speed)")
    else:              # track
        title = f"Trajectory exploration: circuit at constant speed, PRONTO (Algorithm 5), car {s['car']}"
        for variant in ("lt_car", "bicycle"):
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
        png = out_dir / "fig7_track.png"
        caption = ("Fig. 7 of the paper, the circuit at constant speed: the desired curves (LT2-CAR quasi-static), the "
                   "LT-CAR and bicycle-model trajectories PRONTO finds, and their errors along the lap")
    images = [(caption, compact_png(png.read_bytes()))] if png.is_file() else []
    return Section(title=title, html="".join(parts), images=images)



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
    fig.suptitle(f"Chicane, {c.name}: LT-CAR optimum (PRONTO) vs reference (grey: earlier continuation steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)



def plot_track(path_png: Path, path, curves, results, radius, s0, kappa_col: int) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.exploration import last_corner_window, side_slip, speed
    styles = {"lt_car": ("g-", "LT-CAR"), "bicycle": ("r-.", "bicycle")}
    c = curves[-1]
    lo, hi = last_corner_window(path)
    lo, hi = lo + path.length * (lo < s0), hi + path.length * (hi < s0)   # stations of this lap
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
    for variant, steps in results.items():
        X = steps[-1].result.traj.X
        ins.plot(X[sel_in, 1], X[sel_in, 0], styles.get(variant, ("k-",))[0], lw=0.8)
    ins.set_aspect("equal")
    ins.set_xticks([])
    ins.set_yticks([])
    ins.set_title("last corner, 60 m around the LT-CAR's slowest point", fontsize=6)
    sel = (c.station >= lo - 60) & (c.station <= hi + 60)
    for variant, steps in results.items():
        st, lab = styles.get(variant, ("k-", variant))
        s = steps[-1]
        X = s.result.traj.X
        _, off = path.project_many(X[:, 0], X[:, 1], s0=s0)
        from harness.exploration import full_inputs
        U = full_inputs(np.vstack([s.result.traj.U, s.result.traj.U[-1:]]), s.input_names)
        ax[0, 1].plot(s.curve.station, off, st, lw=0.8, label=lab)
        ax[1, 0].plot(s.curve.station, speed(X), st, lw=0.8, label=lab)
        ax[1, 1].plot(s.curve.station[sel], np.degrees(side_slip(X))[sel], st, lw=0.8, label=lab)
        ax[2, 0].plot(s.curve.station[sel], np.degrees(U[sel, 0]), st, lw=0.8, label=lab)
        ax[2, 1].plot(s.curve.station[sel], U[sel, kappa_col], st, lw=0.8, label=lab)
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
    for a, t in zip(ax.flat[1:], ("(b) path error [m] (shaded: last corner)", "(c) speed [m/s]",
                                  "(d) side slip [deg], last corner", "(e) steering [deg], last corner",
                                  "(f) driven-axle longitudinal slip, last corner")):
        a.set_title(t)
        a.set_xlabel("desired station [m]")
        a.legend(fontsize=7)
    fig.suptitle(f"Circuit at {c.extra['v'][0]:g} m/s: desired (LT2-CAR quasi-static), LT-CAR and bicycle optima")
    fig.tight_layout()
    fig.savefig(path_png, dpi=90)
    plt.close(fig)

"""Figures, summary and the paper's qualitative claims for computed manifold slices.

Everything here is read off slices computed through the FMU (harness.manifold); nothing is
hard-coded. The claims of Section III are stated as the paper makes them and then checked against
what the model gives with the paper's own parameters (docs/paper-errata.md E18, E19): a claim that does
not reproduce is reported as such, in plain words.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from harness.manifold import LINEAR_SLIP, Slice, counter_steering, stability_crossings, understeer_gradient

G = 9.81
NEARLY_NEUTRAL = math.radians(0.5) / G   # |K_us| below 0.5 deg per g counts as nearly neutral
MARGINAL = 1e-9     # |max Re(eig)| below this counts as marginal (the straight-line neutral mode)


@dataclass
class Claim:
    key: str
    paper: str                       # what the paper says
    finding: str                     # what the model gives, measured
    reproduces: bool | None          # None: not checked (missing slices)
    data: dict = field(default_factory=dict)

    def line(self) -> str:
        verdict = {True: "REPRODUCES", False: "DOES NOT REPRODUCE", None: "NOT CHECKED"}[self.reproduces]
        return f"[{verdict}] {self.key}: paper: {self.paper}\n    model: {self.finding}"


def _by(slices: Sequence[Slice], car: str, variant: str = "lt_car", labels: dict | None = None) -> list[Slice]:
    out = [s for s in slices if s.spec.car == car and s.spec.variant == variant and s.spec.direction == 1
           and (dict(s.spec.labels) == (labels or {}))]
    return sorted(out, key=lambda s: s.spec.v)


def high_slip_mask(sl: Slice) -> np.ndarray:
    """Points outside the linear region: a slip angle above 5 deg, or past the fold."""
    o = sl.outputs
    return (np.abs(o["beta_front"]) >= LINEAR_SLIP) | (np.abs(o["beta_rear"]) >= LINEAR_SLIP) \
        | (sl.branch != "before_fold")


def unstable_mask(sl: Slice) -> np.ndarray:
    return sl.max_real_eig > MARGINAL


def lt2_deviation(lt: Slice, lt2: Slice, a_lat: float) -> dict[str, float]:
    """Relative difference of beta, delta (LT-CAR vs LT2-CAR) at one a_lat on the before-fold branch."""
    out = {}
    for k, name in ((1, "beta"), (2, "delta")):
        m1 = lt.branch == "before_fold"
        x1 = np.interp(a_lat, lt.a_lat[m1], lt.eta[m1, k])
        x2 = np.interp(a_lat, lt2.a_lat, lt2.eta[:, k])
        out[name] = float(abs(x1 - x2) / max(abs(x2), 1e-300))
    return out


def _stiffness_note(p: dict) -> str:
    """The linear-limit understeer from the tire table: cornering stiffness per unit load d_y c_y b_y."""
    cf = p["d_y_front"] * p["c_y_front"] * p["b_y_front"]
    cr = p["d_y_rear"] * p["c_y_rear"] * p["b_y_rear"]
    k = (1.0 / cf - 1.0 / cr) / p["g"]
    return (f"Cornering stiffness per unit load d_y c_y b_y: front {cf:.2f}, rear {cr:.2f}; with stiffness "
            f"proportional to load the linear-limit K_us = (1/g)(1/C_f - 1/C_r) = {k:+.5f} rad/(m/s^2) "
            f"({'oversteering' if k < 0 else 'understeering'}) whatever the mass distribution (docs/paper-errata.md E18)")


def _same_k0_note(k: dict, ksal: dict) -> str:
    common = [v for v in k if v in ksal]
    if not common:
        return ""
    diff = max(abs(k[v]["k_us_0"] - ksal[v]["k_us_0"]) for v in common)
    sign = "oversteering" if all(k[v]["k_us_0"] < 0 for v in common) else "understeering or mixed"
    return (f"K_us(0) of the sports car minus the saloon's: at most {diff:.1e} rad/(m/s^2) in magnitude; "
            f"the sports car is {sign} in the linear limit")


def check_claims(slices: Sequence[Slice], sensitivity: Sequence[Slice] = (),
                 printed_loss: Sequence[Slice] = ()) -> list[Claim]:
    claims: list[Claim] = []
    sal, spo = _by(slices, "saloon"), _by(slices, "sports")

    # 1. linear region close to LT2-CAR
    pairs = [(lt, l2) for car in ("saloon", "sports") for lt in _by(slices, car)
             for l2 in _by(slices, car, "lt2_car") if l2.spec.v == lt.spec.v]
    if pairs:
        dev = {f"{lt.spec.car}@{lt.spec.v:g}": {a: lt2_deviation(lt, l2, a) for a in (0.5, 2.0, 5.0)}
               for lt, l2 in pairs}
        worst_small = max(d[0.5][k] for d in dev.values() for k in d[0.5])
        worst_mid = max(d[5.0][k] for d in dev.values() for k in d[5.0])
        claims.append(Claim(
            "linear_region_close_to_lt2",
            "for low slips the LT-CAR equilibria are close to the linear-tire (LT2-CAR) ones",
            f"largest relative difference of beta and delta: {100 * worst_small:.2f} % at a_lat = 0.5 m/s^2, "
            f"{100 * worst_mid:.1f} % at a_lat = 5 m/s^2 ({', '.join(dev)})",
            worst_small < 0.02, {"deviation": dev}))
    else:
        claims.append(Claim("linear_region_close_to_lt2", "LT-CAR close to LT2-CAR at low slips",
                            "needs the LT2-CAR slices", None))

    # 2./3. understeer
    def kus(cars: list[Slice]) -> dict[float, dict[str, float]]:
        return {s.spec.v: understeer_gradient(s) for s in cars}

    if sal:
        k = kus(sal)
        under = {v: d["k_us_fit"] > 0 for v, d in k.items()}
        paper_pattern = {v: (v > 10.0) for v in k}
        text = "; ".join(f"v={v:g}: K_us(0) = {d['k_us_0']:+.5f}, K_us(fit) = {d['k_us_fit']:+.5f} rad/(m/s^2)"
                         for v, d in k.items())
        claims.append(Claim(
            "saloon_understeer",
            "saloon car slightly understeering (K_us > 0) except at v = 10 m/s (slightly oversteering)",
            f"{text}: {'understeering' if all(under.values()) else 'oversteering' if not any(under.values()) else 'mixed'}"
            f" in the linear region. {_stiffness_note(sal[0].spec.parameters)}",
            under == paper_pattern, {"k_us": k}))
    else:
        claims.append(Claim("saloon_understeer", "saloon understeering", "needs the saloon slices", None))
    if spo:
        k = kus(spo)
        high = [d for v, d in k.items() if v >= 20]
        ksal = kus(sal) if sal else {}
        text = "; ".join(f"v={v:g}: K_us(0) = {d['k_us_0']:+.5f}, K_us(fit) = {d['k_us_fit']:+.5f}" for v, d in k.items())
        less = all(k[v]["k_us_fit"] < ksal[v]["k_us_fit"] for v in k if v in ksal) if ksal else None
        neutral = all(abs(d["k_us_fit"]) < NEARLY_NEUTRAL for d in high)
        claims.append(Claim(
            "sports_nearly_neutral",
            "sports car less understeering than the saloon, nearly neutral (K_us ~ 0) at higher speeds",
            f"{text} rad/(m/s^2); |K_us(fit)| < 0.5 deg/g at v >= 20: {neutral}; "
            f"K_us below the saloon's at every speed: {less}. {_same_k0_note(k, ksal)}",
            bool(neutral and less) if less is not None else None, {"k_us": k}))
    else:
        claims.append(Claim("sports_nearly_neutral", "sports nearly neutral", "needs the sports slices", None))

    # 4./5. stability in the high-slip region
    def unstable_share(cars: list[Slice]) -> tuple[float, int, list[str]]:
        n = u = 0
        where = []
        for s in cars:
            m = high_slip_mask(s)
            n += int(m.sum())
            u += int((m & unstable_mask(s)).sum())
            for a, br, kind in stability_crossings(s):
                if abs(a) > 0 and kind:
                    where.append(f"v={s.spec.v:g}: {kind} at a_lat = {a:.3f} ({br})")
        return (u / n if n else float("nan")), n, where

    if sal:
        share, n, where = unstable_share(sal)
        claims.append(Claim(
            "saloon_unstable_high_slip",
            "in the high-slip region the saloon car's equilibria are unstable (Fig. 3d)",
            f"{100 * share:.0f} % of {n} high-slip equilibria unstable; crossings: {'; '.join(where) or 'none'}",
            share > 0.5, {"unstable_share": share}))
    if spo:
        share, n, where = unstable_share(spo)
        claims.append(Claim(
            "sports_stable_high_slip",
            "in the high-slip region the sports car's equilibria are stable (Fig. 3h)",
            f"{100 * share:.0f} % of {n} high-slip equilibria unstable; crossings: {'; '.join(where) or 'none'}",
            share == 0.0, {"unstable_share": share}))

    # 6./7. centre-of-mass sensitivity and counter-steering (Fig. 4)
    if sensitivity:
        rows = []
        behind, ahead = [], []
        for s in sorted(sensitivity, key=lambda s: s.spec.labels.get("sweep_value", 0)):
            b = s.spec.parameters["b"]
            half = 0.5 * (s.spec.parameters["a"] + b)
            cs = counter_steering(s)
            i_max = int(np.argmax(np.abs(s.outputs["beta_rear"])))
            at_max = bool(cs[i_max])
            rows.append(f"b={b:g}: {int(cs.sum())} counter-steering equilibria"
                        + (f" (from a_lat = {s.a_lat[cs][0]:.3f} on {s.branch[cs][0]}, at the largest rear slip "
                           f"{math.degrees(abs(s.outputs['beta_rear'][i_max])):.1f} deg: {at_max})" if cs.any() else "")
                        + f", {len(s.turning_points)} a_lat turning point(s)")
            (behind if b < half else ahead).append((s, int(cs.sum()), at_max))
        claims.append(Claim(
            "cg_behind_half_wheelbase_same_structure",
            "centre of mass between the rear contact point and half the wheelbase: same structure as Fig. 3e-g",
            "; ".join(rows[:len(behind)]) or "no such b in the sweep",
            all(n == 0 for _, n, _ in behind) if behind else None))
        claims.append(Claim(
            "cg_ahead_counter_steering",
            "centre of mass ahead of half the wheelbase: the equilibria at the highest rear slips are "
            "counter-steered (Fig. 4d)",
            "; ".join(rows[len(behind):]) or "no such b in the sweep",
            all(n > 0 and at for _, n, at in ahead) if ahead else None))

    # 8. Corollary 2.6 along the traced curves
    allsl = list(slices) + list(sensitivity)
    if allsl:
        dets = [float(np.min(s.outputs["det_extended_mass_matrix"])) for s in allsl if s.spec.variant != "bicycle"]
        claims.append(Claim(
            "extended_mass_matrix_invertible",
            "Corollary 2.6: for these cars' parameters the extended mass matrix is invertible (the paper: for "
            "the Appendix A parameters)",
            f"smallest det along all traced curves: {min(dets):.4g} (> 0)", min(dets) > 0))

    # 9. loss-function form (docs/paper-errata.md E10)
    if printed_loss:
        rows, changes = [], {}
        for p in printed_loss:
            std = [s for s in slices if s.spec.car == p.spec.car and s.spec.v == p.spec.v
                   and s.spec.variant == "lt_car" and s.spec.direction == 1 and not s.spec.labels]
            if std and std[0].fold_a_lat and p.fold_a_lat:
                rows.append(f"{p.spec.car}@{p.spec.v:g}: fold {std[0].fold_a_lat:.3f} (standard) vs "
                            f"{p.fold_a_lat:.3f} m/s^2 (printed)")
                changes.setdefault(p.spec.car, []).append(p.fold_a_lat / std[0].fold_a_lat - 1.0)
        sal_change = min(changes.get("saloon", [float("nan")]))
        claims.append(Claim("loss_function_form",
                            "(docs/paper-errata.md E10, not the paper) the printed loss function changes the front-wheel-drive "
                            "saloon's lateral limit a lot",
                            f"saloon fold at least {100 * sal_change:+.0f} % with the printed form; " + "; ".join(rows),
                            (sal_change > 0.1) if "saloon" in changes else None, {"relative_change": changes}))
    return claims


def _deg_per_g(k: float) -> float:
    return math.degrees(k) * G


def summary_lines(slices: Sequence[Slice], claims: Sequence[Claim], sensitivity: Sequence[Slice] = ()) -> list[str]:
    lines = ["Equilibrium manifold (Section III), computed through the FMU", ""]
    lines.append("Maximum lateral acceleration (the fold) per car and speed, right turns:")
    for s in sorted([s for s in slices if s.spec.direction == 1], key=lambda s: (s.spec.car, s.spec.variant, s.spec.v)):
        k = understeer_gradient(s)
        fold = s.fold_a_lat
        fold_txt = f"{fold:.4f} m/s^2 ({fold / G:.3f} g)" if fold is not None else "no fold"
        lines.append(f"  {s.spec.car:>8s} {s.spec.variant:7s} v = {s.spec.v:5.1f} m/s: max a_lat = "
                     f"{s.max_abs_a_lat:.4f} m/s^2, fold {fold_txt}; K_us(0) = {k['k_us_0']:+.3e} rad/(m/s^2) "
                     f"({_deg_per_g(k['k_us_0']):+.3f} deg/g), K_us(fit, slips < 5 deg) = {k['k_us_fit']:+.3e} "
                     f"({_deg_per_g(k['k_us_fit']):+.3f} deg/g), K_a = {k['k_a']:.5f}; "
                     f"{len(s.eta)} points, {s.points_past_fold()} past the fold, "
                     f"{s.corrector_iterations} Newton iterations, {s.seconds:.3f} s")
        cross = [c for c in stability_crossings(s) if abs(c[0]) > 0]
        unstable = int(unstable_mask(s).sum())
        if cross:
            txt = "; ".join(f"{kind} at a_lat = {a:.3f} m/s^2 ({br})" for a, br, kind in cross)
        else:
            txt = "stable at every point" if unstable == 0 else f"{unstable} unstable points"
        lines.append(f"           stability: {txt}; the straight-line point a_lat = 0 is marginal "
                     f"(max Re = {s.max_real_eig[0]:.1e}: v is neutral at fixed kappa)")
        lines.append(f"           stopped: {s.stop_reason}")
    if sensitivity:
        lines += ["", "Centre-of-mass sensitivity (Fig. 4):"]
        for s in sorted(sensitivity, key=lambda s: s.spec.parameters["b"]):
            cs = counter_steering(s)
            lines.append(f"  {s.spec.car} b = {s.spec.parameters['b']:.3f} m, a = {s.spec.parameters['a']:.3f} m, "
                         f"v = {s.spec.v:g}: fold a_lat = {s.fold_a_lat if s.fold_a_lat is None else round(s.fold_a_lat, 4)}"
                         f" m/s^2, {int(cs.sum())} counter-steering equilibria, stopped: {s.stop_reason}")
    lines += ["", "The paper's claims, checked one by one:"]
    lines += [c.line() for c in claims]
    return lines


def summary_records(slices: Sequence[Slice], sensitivity: Sequence[Slice] = ()) -> dict:
    """The summary as records for the report's tables (written as summary.json beside summary.txt)."""
    rows = []
    for s in sorted([s for s in slices if s.spec.direction == 1], key=lambda s: (s.spec.car, s.spec.variant, s.spec.v)):
        k = understeer_gradient(s)
        cross = [c for c in stability_crossings(s) if abs(c[0]) > 0]
        unstable = int(unstable_mask(s).sum())
        if cross:
            stab = "; ".join(f"{kind} at a_lat = {a:.2f} m/s^2 ({br.replace('_', ' ')})" for a, br, kind in cross)
        else:
            stab = "stable at every point" if unstable == 0 else f"{unstable} unstable points"
        rows.append({"car": s.spec.car, "model": s.spec.variant, "v": s.spec.v, "max_a_lat": s.max_abs_a_lat,
                     "fold_a_lat": s.fold_a_lat, "k_us_0_deg_per_g": _deg_per_g(k["k_us_0"]),
                     "k_us_fit_deg_per_g": _deg_per_g(k["k_us_fit"]), "points": len(s.eta),
                     "past_fold": s.points_past_fold(), "stability": stab, "stopped": s.stop_reason})
    sens = [{"car": s.spec.car, "a": s.spec.parameters["a"], "b": s.spec.parameters["b"], "v": s.spec.v,
             "fold_a_lat": s.fold_a_lat, "counter_steering": int(counter_steering(s).sum()), "stopped": s.stop_reason}
            for s in sorted(sensitivity, key=lambda s: s.spec.parameters["b"])]
    return {"slices": rows, "sensitivity": sens}


def _summary_tables_html(summary: dict) -> str:
    from harness.report import _round_value, esc, table_html

    def num(v, unit=""):
        return "none" if v is None else esc(_round_value(v)) + (f" {unit}" if unit else "")
    head = ["car", "model", "v [m/s]", "max a_lat [m/s^2]", "fold at a_lat [m/s^2]", "K_us at 0 [deg/g]",
            "K_us fit, slips < 5 deg [deg/g]", "points (past the fold)", "stability", "continuation stopped"]
    rows = [[esc(r["car"]), esc(r["model"].replace("_", "-").upper()), num(r["v"]), num(r["max_a_lat"]),
             num(r["fold_a_lat"]), num(r["k_us_0_deg_per_g"]), num(r["k_us_fit_deg_per_g"]),
             f"{r['points']} ({r['past_fold']})", f'<div class="l">{esc(r["stability"])}</div>',
             f'<div class="l small">{esc(r["stopped"])}</div>']
            for r in summary.get("slices", [])]
    html = ("<h3>Slices: the largest lateral acceleration (the fold) and the understeer gradient, right turns</h3>"
            + table_html(head, rows, left=2))
    if summary.get("sensitivity"):
        head = ["car", "a [m]", "b [m]", "v [m/s]", "fold at a_lat [m/s^2]", "counter-steering equilibria",
                "continuation stopped"]
        rows = [[esc(r["car"]), num(r["a"]), num(r["b"]), num(r["v"]), num(r["fold_a_lat"]), str(r["counter_steering"]),
                 f'<div class="l small">{esc(r["stopped"])}</div>'] for r in summary["sensitivity"]]
        html += "<h3>Centre-of-mass sensitivity (Fig. 4)</h3>" + table_html(head, rows, left=1)
    return html


FIGURE_CAPTIONS = {
    "fig3": "Fig. 3 of the paper for car {car}: side slips, driven-axle force coefficient, steering angle (dash-dot: "
            "Ackermann) and the largest real part of the eigenvalues against the lateral acceleration, one line per "
            "speed; o marks the fold (the largest lateral acceleration), x the unstable equilibria",
    "fig4": "Fig. 4 of the paper for car {car}: the same quantities for several centre-of-mass positions (b, the "
            "distance from the centre of mass to the rear axle); red diamonds mark counter-steering equilibria",
}


def _caption(stem: str) -> str:
    kind, _, car = stem.partition("_")
    return FIGURE_CAPTIONS.get(kind, "{car}").format(car=car or "?")


# ---------------------------------------------------------------------------------- figures

def _mu_x_driven(s: Slice) -> np.ndarray:
    return s.outputs["mu_front_x"] if s.spec.driven_axle == "front" else s.outputs["mu_rear_x"]


def plot_fig3(car_slices: Sequence[Slice], lt2: Sequence[Slice], path: Path) -> Path:
    """Fig. 3 for one car: beta_r, beta_f, mu_x (driven axle), delta with the Ackermann lines, max Re(eig)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 3, figsize=(13, 7.6))  # readable at the report's width (about 1150 px)
    axes = list(grid.flat)[:5]
    grid.flat[5].axis("off")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    car = car_slices[0].spec.car if car_slices else "?"
    for i, s in enumerate(sorted(car_slices, key=lambda s: s.spec.v)):
        c = colors[i % len(colors)]
        a = s.a_lat
        lab = f"v = {s.spec.v:g} m/s"
        axes[0].plot(a, np.degrees(s.outputs["beta_rear"]), color=c, label=lab)
        axes[1].plot(a, np.degrees(s.outputs["beta_front"]), color=c, label=lab)
        axes[2].plot(a, _mu_x_driven(s), color=c, label=lab)
        axes[3].plot(a, np.degrees(s.eta[:, 2]), color=c, label=lab)
        k_a = (s.spec.parameters["a"] + s.spec.parameters["b"]) / s.spec.v ** 2
        xs = np.array([0.0, np.max(a)])
        axes[3].plot(xs, np.degrees(k_a * xs), color=c, linestyle="-.", linewidth=0.8)
        axes[4].plot(a, s.max_real_eig, color=c, label=lab)
        un = unstable_mask(s)
        if un.any():
            axes[4].plot(a[un], s.max_real_eig[un], "x", color="red", markersize=4)
        if s.fold_index is not None:
            f = s.fold_index
            for ax, y in zip(axes, (np.degrees(s.outputs["beta_rear"][f]), np.degrees(s.outputs["beta_front"][f]),
                                    _mu_x_driven(s)[f], np.degrees(s.eta[f, 2]), s.max_real_eig[f])):
                ax.plot([a[f]], [y], "o", color=c, markersize=4)
    for s in lt2:
        axes[0].plot(s.a_lat, np.degrees(s.outputs["beta_rear"]), "k--", linewidth=1, label=f"LT2-CAR v = {s.spec.v:g}")
        axes[1].plot(s.a_lat, np.degrees(s.outputs["beta_front"]), "k--", linewidth=1, label=f"LT2-CAR v = {s.spec.v:g}")
    titles = ("rear side slip beta_r [deg]", "front side slip beta_f [deg]",
              f"longitudinal force coefficient mu_x ({car_slices[0].spec.driven_axle if car_slices else ''} axle)",
              "steering angle delta [deg] (dash-dot: Ackermann)", "max Re(eigenvalue) [1/s] (x: unstable)")
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=10)
        ax.set_xlabel("a_lat [m/s^2]")
        ax.grid(True, alpha=0.3)
    axes[4].axhline(0.0, color="k", linewidth=0.6)
    handles, labels = axes[0].get_legend_handles_labels()
    grid.flat[5].legend(handles, labels, loc="center", fontsize=10, frameon=False)
    fig.suptitle(f"Equilibrium manifold, {car} (o: fold, the maximum lateral acceleration)", fontsize=12)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_fig4(sens: Sequence[Slice], path: Path) -> Path:
    """Fig. 4: beta_r, beta_f, mu_x, delta for several centre-of-mass positions; red diamonds mark
    the counter-steering equilibria (delta against the turn)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 2, figsize=(12, 7.6))  # readable at the report's width
    axes = list(grid.flat)
    colors = ("tab:blue", "tab:green", "tab:red", "tab:purple", "tab:orange")
    for i, s in enumerate(sorted(sens, key=lambda s: s.spec.parameters["b"])):
        c = colors[i % len(colors)]
        a = s.a_lat
        ys = (np.degrees(s.outputs["beta_rear"]), np.degrees(s.outputs["beta_front"]), _mu_x_driven(s),
              np.degrees(s.eta[:, 2]))
        lab = f"b = {s.spec.parameters['b']:g} m"
        cs = counter_steering(s)
        idx = np.flatnonzero(cs)
        if len(idx) > 12:
            idx = idx[np.linspace(0, len(idx) - 1, 12).astype(int)]
        for ax, y in zip(axes, ys):
            ax.plot(a, y, color=c, label=lab)
            if len(idx):
                ax.plot(a[idx], y[idx], "D", color="red", markersize=4, markerfacecolor="none")
    titles = ("rear side slip beta_r [deg]", "front side slip beta_f [deg]", "longitudinal force coefficient mu_x",
              "steering angle delta [deg] (red diamonds: counter-steering)")
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=10)
        ax.set_xlabel("a_lat [m/s^2]")
        ax.grid(True, alpha=0.3)
    axes[3].axhline(0.0, color="k", linewidth=0.6)
    axes[0].legend(fontsize=9)
    if sens:
        s0 = sens[0]
        fig.suptitle(f"Centre-of-mass sensitivity, {s0.spec.car}, v = {s0.spec.v:g} m/s, "
                     f"a + b = {s0.spec.parameters['a'] + s0.spec.parameters['b']:g} m", fontsize=12)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def report_section(out_dir: Path):
    """The equilibrium-manifold report section (harness.report.Section) from a study's output folder
    (harness.manifold_study.write_manifold_outputs): summary, the paper's claims checked, the figures."""
    import json

    from harness.report import Section, compact_png, esc
    out_dir = Path(out_dir)
    claims = json.loads((out_dir / "claims.json").read_text())
    rows = "".join(
        f"<tr><td class=\"l\">{esc(c['paper'])}</td><td class=\"l\">{esc(c['finding'])}</td>"
        f"<td class=\"{'pass' if c['reproduces'] else 'fail'}\">{'yes' if c['reproduces'] else 'no'}</td></tr>"
        for c in claims)
    summary_json = out_dir / "summary.json"
    if summary_json.is_file():
        body = _summary_tables_html(json.loads(summary_json.read_text()))
    else:  # a study written before summary.json existed
        body = f"<pre>{esc((out_dir / 'summary.txt').read_text())}</pre>"
    html = (f"<p>Slices of the equilibrium manifold (Section III) traced by predictor-corrector continuation "
            f"on the FMU; files in <code>{esc(out_dir)}</code> (summary.txt has every number).</p>" + body
            + f"<h3>The paper's claims, checked</h3><table><tr><th class=\"l\">paper</th><th class=\"l\">this model</th>"
            f"<th>reproduces</th></tr>{rows}</table>")
    images = [(_caption(p.stem), compact_png(p.read_bytes())) for p in sorted(out_dir.glob("fig*.png"))]
    return Section("Equilibrium manifold (Section III)", html, images)

"""The paper's qualitative claims against our runs: one sentence per claim, computed from
the summaries it describes."""

from __future__ import annotations

import pandas as pd
from scipy import stats

from stbphd_cli.report.tables import select


def verdict(ok: bool) -> str:
    return "supported" if ok else "not supported"


def claims(df: pd.DataFrame) -> list[str]:
    """Each of the paper's qualitative claims, and whether our runs support it."""
    out = []
    t4 = select(df, "table4")
    t4 = t4[t4["controller"] == "none"] if "controller" in t4 else t4
    if not t4.empty:
        means = t4.groupby("filter")[["ospa_pct", "mean_error_cm"]].mean()
        best_o, best_d = means["ospa_pct"].idxmin(), means["mean_error_cm"].idxmin()
        if "stb_phd" in means.index:
            ok = best_o == "stb_phd" and best_d == "stb_phd"
            stb = means.loc["stb_phd"]
            out.append(
                f"**STB-PHD best on OSPA and d̄ (Table 4): {verdict(ok)}.** Lowest mean OSPA: "
                f"{best_o} ({means.loc[best_o, 'ospa_pct']:.2f} %; stb_phd {stb['ospa_pct']:.2f} "
                f"%); lowest d̄: {best_d} ({means.loc[best_d, 'mean_error_cm']:.3f} cm; stb_phd "
                f"{stb['mean_error_cm']:.3f} cm)."
            )
        else:
            out.append("**STB-PHD best (Table 4):** no stb_phd runs.")
    t5 = select(df, "table5")
    if not t5.empty:
        o = t5.groupby("gamma")["ospa_pct"].mean()
        g_best = float(o.idxmin())
        u = g_best not in (o.index.min(), o.index.max())
        ok = u and abs(g_best - 0.7) <= 0.2
        by_gamma = ", ".join(f"{g:g}: {v:.2f} %" for g, v in o.items())
        where = " (interior)" if u else " (an end point: no U shape)"
        out.append(
            f"**U-shaped γ curve with its optimum near 0.7 (Table 5): {verdict(ok)}.** "
            f"Mean OSPA by γ: {by_gamma}; minimum at γ = {g_best:g}{where}."
        )
    t7 = select(df, "table7")
    t7 = t7[t7["controller"] == "none"] if "controller" in t7 else t7
    if not t7.empty:
        by_loss = t7.groupby("loss")["ospa_pct"].mean()
        by_mass = t7.groupby("mass")["ospa_pct"].mean()
        r_loss, r_mass = by_loss.max() - by_loss.min(), by_mass.max() - by_mass.min()
        out.append(
            f"**Loss rate raises OSPA more than mass does (Table 7): {verdict(r_loss > r_mass)}.** "
            f"Range of mean OSPA over loss rates {r_loss:.2f} points, over masses "
            f"{r_mass:.2f} points."
        )
        fit = stats.linregress(t7["mass_kg"], t7["comp_time_s"])
        ok = fit.pvalue < 0.05 and fit.slope > 0
        out.append(
            f"**Computation time linear in mass (Table 7): {verdict(ok)}.** Least-squares slope "
            f"{fit.slope * 1e3:.3g} ms/kg (p = {fit.pvalue:.2g}, R² = {fit.rvalue**2:.2f}, "
            f"N = {len(t7)}). With the point-mass dynamics the filter's cost does not depend on "
            "the mass; the paper's trend would come from the FEM body's element count, which "
            "the filter never sees."
        )
    return out

"""The statistics that decide the paper's claims (report/stats.py, report/claims.py):
against scipy and hand results on constructed data, and verdicts on constructed summaries
where a claim is true (supported) and where it is false (contradicted)."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from stbphd_cli.report import stats
from stbphd_cli.report.claims import all_claims, claims_frame, paper_gamma_star, paper_trend


def test_holm_by_hand():
    """p = (0.01, 0.04, 0.03, 0.005), m = 4: sorted 0.005, 0.01, 0.03, 0.04 -> 4*0.005 =
    0.02, 3*0.01 = 0.03, 2*0.03 = 0.06, max(0.06, 1*0.04) = 0.06, in the given order."""
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, float("nan")])[0] == pytest.approx(0.5)
    assert np.isnan(stats.holm([0.5, float("nan")])[1])


def test_signed_rank_p_is_scipys_and_a_known_shift_is_detected():
    rng = np.random.default_rng(0)
    d = rng.normal(0.4, 1.0, 80)
    assert stats.signed_rank_p(d) == pytest.approx(sps.wilcoxon(d).pvalue)
    t = stats.paired_test(d)
    assert t.p < 0.01 and t.ci_low < t.effect < t.ci_high and t.ci_low > 0
    assert stats.verdict(t.effect, t.p, +1) == "supported"
    assert stats.verdict(t.effect, t.p, -1) == "contradicted"


def test_a_zero_shift_is_not_detected():
    """Over 200 constructed samples without a shift, ~5 % are significant at 0.05 (binomial:
    at most 8 % here), and a verdict is then undecided with a finite N to decide."""
    rng = np.random.default_rng(1)
    ps = [stats.paired_test(rng.normal(0.0, 1.0, 40)).p for _ in range(200)]
    assert np.mean(np.array(ps) < 0.05) < 0.08
    t = stats.paired_test(rng.normal(0.0, 1.0, 40))
    assert stats.verdict(t.effect, 0.5, -1) == "undecided"
    assert stats.paired_test(np.zeros(10)).p == 1.0
    assert np.isnan(stats.n_to_decide(0.0, 1.0))


def test_bootstrap_interval_covers_the_mean_at_its_level():
    """The percentile interval of the mean of N(1, 1) samples of 30 holds 1 in ~95 % of
    400 constructed samples (89-99 % allowed)."""
    rng = np.random.default_rng(2)
    hits = [
        stats.bootstrap_ci(rng.normal(1.0, 1.0, 30), resamples=2000, seed=i) for i in range(400)
    ]
    cover = np.mean([lo <= 1.0 <= hi for lo, hi in hits])
    assert 0.89 < cover < 0.99


def test_n_to_decide_is_the_power_calculation():
    """n = ((z_0.975 + z_0.8) sd / mean)^2 / (3/pi): 0.2 sd effect -> 206 trials; with 4
    comparisons the level is 0.05 / 4; simulated, that N decides the claim in ~80 % of cases."""
    z = sps.norm.ppf(0.975) + sps.norm.ppf(0.8)
    assert stats.n_to_decide(0.2, 1.0) == np.ceil((z / 0.2) ** 2 / (3 / np.pi))
    z4 = sps.norm.ppf(1 - 0.05 / 8) + sps.norm.ppf(0.8)
    assert stats.n_to_decide(0.2, 1.0, m=4) == np.ceil((z4 / 0.2) ** 2 / (3 / np.pi))
    n = int(stats.n_to_decide(0.5, 1.0))
    rng = np.random.default_rng(3)
    power = np.mean([stats.signed_rank_p(rng.normal(0.5, 1.0, n)) < 0.05 for _ in range(300)])
    assert 0.7 < power < 0.92
    assert stats.n_to_decide(1.0, 0.0) == stats.min_signed_rank_n() == 6  # 2 / 2^6 < 0.05


def summaries(tag: str, rows: list[dict], n: int = 40, seed: int = 0) -> pd.DataFrame:
    base = {
        "tag": tag,
        "controller": "none",
        "world": "ideal",
        "prediction": "force",
        "seed": 0,
        "source": "simulator",
        "dynamics": "point_mass",
        "reference": "dead_reckoning",
        "reference_init": "prior",
        "compensation": "pseudo_measurement",
        "reweight": "False",
        "knob": "",
        "comp_time_s": 0.01,
        "cog_time_s": 0.0,
        "atcd_pct": 10.0,
        "mean_error_cm": 1.0,
        "gamma": float("nan"),
        "loss": 0.05,
        "mass": 29.25,
    }
    out = []
    for r in rows:
        for t in range(n):
            out.append(
                {**base, "trial": t, **{k: (v(t) if callable(v) else v) for k, v in r.items()}}
            )
    return pd.DataFrame(out)


def table4_frame(stb_better: bool) -> pd.DataFrame:
    """STB-PHD and the four paper baselines on 40 shared trials; STB-PHD's OSPA per trial
    2 points below (or above) each baseline's, plus trial-level noise shared by all."""
    rng = np.random.default_rng(4)
    common = rng.normal(15, 3, 40)
    shift = -2.0 if stb_better else 2.0
    rows = [{"filter": "stb_phd", "ospa_pct": lambda t: common[t] + shift + 0.3 * np.sin(t)}]
    for name in ("lmb", "tpmbm", "phd_ha", "smc_phd"):
        for pred in ("force", "kinematic"):
            rows.append(
                {
                    "filter": name,
                    "prediction": pred,
                    "ospa_pct": lambda t: common[t] + 0.3 * np.cos(t),
                }
            )
    return summaries("table4", rows)


@pytest.mark.parametrize("true_claim, expected", [(True, "supported"), (False, "contradicted")])
def test_table4_verdict_follows_the_data(true_claim, expected):
    cf = claims_frame(all_claims(table4_frame(true_claim)))
    ospa = cf[cf["claim"].str.startswith("table4 OSPA")]
    assert len(ospa) == 8  # 4 baselines x (paper setting, fair setting)
    assert set(ospa["verdict"]) == {expected}
    assert (ospa["ci_low"] <= ospa["effect"]).all() and (ospa["effect"] <= ospa["ci_high"]).all()
    assert ospa["effect"].to_numpy() == pytest.approx(-2.0 if true_claim else 2.0, abs=0.5)
    # ATCD and d-bar are equal for all: undecided, no difference at all.
    atcd = cf[cf["claim"].str.startswith("table4 ATCD")]
    assert set(atcd["verdict"]) == {"undecided"} and atcd["n_to_decide"].isna().all()


def table5_frame(interior_best: bool) -> pd.DataFrame:
    rng = np.random.default_rng(5)
    common = rng.normal(15, 3, 40)
    rows = []
    for g in (0.0, 0.3, 0.5, 0.7, 1.0):
        dip = -3.0 * (0 < g < 1) if interior_best else 3.0 * (0 < g < 1)
        rows.append(
            {
                "filter": "stb_phd",
                "gamma": g,
                "ospa_pct": lambda t, dip=dip, g=g: common[t] + dip + 0.2 * np.sin(7 * t + g),
                "mean_error_cm": lambda t, g=g: 1.0 - 0.5 * g + 0.05 * np.sin(t),
                "atcd_pct": lambda t, g=g: 10.0 + 4.0 * g + 0.1 * np.cos(t),
            }
        )
    return summaries("table5", rows)


@pytest.mark.parametrize("interior_best, expected", [(True, "supported"), (False, "contradicted")])
def test_table5_interior_optimum_and_trends(interior_best, expected):
    cf = claims_frame(all_claims(table5_frame(interior_best)))
    opt = cf[cf["claim"].str.contains("γ\\*")]
    assert len(opt) == 4 and set(opt["verdict"]) == {expected}
    assert any(f"γ = {paper_gamma_star():g} (the paper's γ*)" in c for c in opt["claim"])
    # d-bar falls with gamma as the paper's does; ATCD rises here, against the paper's fall.
    assert paper_trend("mean_error_cm") == -1 and paper_trend("atcd_pct") == -1
    dbar = cf[cf["claim"].str.startswith("table5 d̄")]
    atcd = cf[cf["claim"].str.startswith("table5 ATCD")]
    assert dbar["verdict"].tolist() == ["supported"] and atcd["verdict"].tolist() == [
        "contradicted"
    ]
    assert dbar["effect"].iloc[0] == pytest.approx(-0.5, abs=0.01)


def test_table7_two_factor_model():
    """OSPA = 10 + 40 loss + 0.1 mass + noise: the loss rate raises OSPA (4 points over
    0.05-0.15) far more than the mass does (0.05 points over 5.25-5.74): supported."""
    rng = np.random.default_rng(6)
    rows = [
        {
            "filter": "stb_phd",
            "loss": lo,
            "mass": m,
            "ospa_pct": lambda t, lo=lo, m=m: 10 + 40 * lo + 0.1 * m + rng.normal(0, 0.5),
        }
        for m in (5.25, 5.42, 5.74)
        for lo in (0.05, 0.10, 0.15)
    ]
    cf = claims_frame(all_claims(summaries("table7", rows, n=20)))
    rise = cf[cf["claim"].str.contains("rises with the loss")].iloc[0]
    more = cf[cf["claim"].str.contains("more than the mass")].iloc[0]
    assert rise["verdict"] == more["verdict"] == "supported"
    assert rise["effect"] == pytest.approx(4.0, abs=0.3)
    time = cf[cf["claim"].str.contains("computation time")].iloc[0]
    assert time["verdict"] == "undecided" and "no per-element CoG computation" in time["setting"]


def test_every_claim_row_has_its_interval_around_its_effect():
    cf = claims_frame(
        all_claims(pd.concat([table4_frame(True), table5_frame(True)], ignore_index=True))
    )
    ok = cf.dropna(subset=["ci_low", "ci_high"])
    assert len(ok) and ((ok["ci_low"] <= ok["effect"]) & (ok["effect"] <= ok["ci_high"])).all()
    assert set(cf["verdict"]) <= set(stats.VERDICTS)
    assert list(cf.columns) == [
        "claim",
        "setting",
        "verdict",
        "effect",
        "ci_low",
        "ci_high",
        "p",
        "n",
        "n_to_decide",
    ]


def test_no_report_sentence_without_its_data(tmp_path):
    """A report of table-5 runs only: no Table 4 or Table 7 claim sentence, and every claim
    sentence carries its effect, interval, p and N."""
    from test_report import fake_run

    from stbphd_cli.report.write import write_report

    for i, g in enumerate((0.0, 0.5, 1.0)):
        fake_run(
            tmp_path / "runs",
            f"g{i}",
            "table5",
            [{"gamma": g, "ospa_pct": 3.0 + i + 0.1 * t} for t in range(8)],
            f"h{i}",
        )
    write_report([tmp_path / "runs"], tmp_path / "rep")
    text = (tmp_path / "rep" / "report.md").read_text()
    claims = [ln for ln in text.splitlines() if ln.startswith("- **")]
    assert claims and all(c.startswith("- **table5") for c in claims)
    assert all("effect" in c and "p = " in c and "N = " in c for c in claims)
    assert "table4" not in text.split("## Table3")[0] and "Table 7" not in text
    cf = pd.read_csv(tmp_path / "rep" / "claims.csv")
    assert len(cf) == len(claims)

"""The statistics that decide the paper's claims (report/stats.py) against scipy, closed
forms and brute force; their coverage and error rates on simulated data with a fixed seed;
the design file (report/design.py); and the claims (report/claims.py) on constructed
summaries where the truth is known: verdicts, coincident methods, timing minima, families."""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from stbphd_cli.report import stats
from stbphd_cli.report.claims import all_claims, claims_frame, paper_gamma_star, with_settings
from stbphd_cli.report.claims_text import mismatch_map, tally
from stbphd_cli.report.design import DesignError, load_design, parse


# ---------------------------------------------------------------- the trimmed mean
def test_trimmed_mean_and_its_standard_error_by_hand():
    """n = 10, g = 0.2: k = 2 trimmed each side; s_w from the winsorized sample (scipy's
    winsorize), se = s_w / (0.6 sqrt(10))."""
    d = np.array([3.1, -0.4, 7.9, 1.2, 0.3, 12.5, -2.2, 0.8, 1.9, 2.4])
    est, se = stats.trimmed_stats(d)
    assert est == pytest.approx(sps.trim_mean(d, 0.2))
    w = np.asarray(sps.mstats.winsorize(d, limits=(0.2, 0.2)))
    assert se == pytest.approx(w.std(ddof=1) / (0.6 * math.sqrt(10)))
    assert se == pytest.approx(float(sps.mstats.trimmed_stde(d, limits=(0.2, 0.2))))


def test_percentile_interval_is_the_brute_force_one():
    """The interval from the same resamples recomputed one by one with scipy: the j-th and
    k-th of the sorted trimmed means, j = floor(0.025 (B + 1)), k = ceil(0.975 (B + 1))."""
    rng = np.random.default_rng(0)
    d = rng.lognormal(0, 1, 15)
    t = stats.trimmed(d, resamples=199, seed=3)
    idx = np.random.default_rng(3).integers(0, d.size, size=(199, d.size))
    boot = sorted(sps.trim_mean(d[i], 0.2) for i in idx)
    assert t.interval(0.05) == pytest.approx((boot[5 - 1], boot[195 - 1]))
    assert t.interval(0.01) == pytest.approx((boot[1 - 1], boot[199 - 1]))
    assert t.effect == pytest.approx(sps.trim_mean(d, 0.2)) and t.n == 15


def test_trimmed_interval_covers_skewed_and_outage_differences():
    """At n = 12, 300 samples each: the 95 % interval holds the population trimmed mean in
    >= 90 % of lognormal and outage-type (10 % of trials 8 sd away) samples."""
    rng = np.random.default_rng(1)

    def outage(size):
        return np.where(rng.random(size) < 0.1, 8 + rng.normal(0, 1, size), rng.normal(0, 1, size))

    for draw in (lambda s: rng.lognormal(0, 1, s), outage):
        big = np.sort(draw(1_000_000))
        truth = sps.trim_mean(big, 0.2)
        hits = [
            (lambda iv: iv[0] <= truth <= iv[1])(stats.trimmed(draw(12)).interval(0.05))
            for _ in range(300)
        ]
        assert np.mean(hits) >= 0.9


# ---------------------------------------------------------------- the sign share
def test_sign_share_is_clopper_pearson():
    d = np.array([1.0, 0.0, 0.0, 2.0, -0.5, np.inf, 0.0, 3.0, -np.inf, 0.4, np.nan])
    s = stats.sign_share(d)
    assert (s.positive, s.differing, s.n) == (5, 7, 10)
    ci = sps.binomtest(5, 7).proportion_ci(0.95, method="exact")
    assert s.interval(0.05) == pytest.approx((2 * ci.low - 1, 2 * ci.high - 1))
    assert s.effect == pytest.approx(2 * 5 / 7 - 1)
    # Its zone p is the central exact binomial p at the edge: 2 P(X >= x | pi0).
    s = stats.sign_share(np.array([1.0] * 14 + [-1.0] * 2))
    pi0 = (0.25 + 1) / 2
    expected = 2 * sps.binom.sf(13, 16, pi0)
    assert stats.zone_p(s, 1, 0.25) == pytest.approx(expected, rel=1e-6)


# ---------------------------------------------------------------- verdicts
@dataclass(frozen=True)
class Normal:
    """A stand-in estimate with the normal interval effect -+ z_(1-a/2) se."""

    effect: float
    se: float
    n: int = 30
    estimand: str = "normal"
    p_floor: float = 1e-300

    def interval(self, a):
        h = sps.norm.ppf(1 - a / 2) * self.se
        return self.effect - h, self.effect + h


@pytest.mark.parametrize(
    "effect, se, sigma, verdict",
    [
        (-3.0, 0.5, -1, "supported"),  # beyond -s in the claimed direction
        (-3.0, 0.5, +1, "contradicted"),
        (3.0, 0.5, -1, "contradicted"),
        (0.1, 0.2, -1, "equivalent"),  # the 95 % interval inside +-1
        (0.1, 0.2, 0, "equivalent"),
        (3.0, 0.5, 0, "contradicted"),
        (-1.2, 0.5, -1, "undecided"),  # beyond s but not significantly so
        (0.5, 0.5, -1, "undecided"),
    ],
)
def test_verdict_zones(effect, se, sigma, verdict):
    d = stats.decide(Normal(effect, se), sigma, 1.0)
    assert d.verdict == verdict
    assert (d.p <= 0.05) == (verdict != "undecided")
    if verdict in ("supported", "contradicted"):
        assert not d.ci_low <= 0 <= d.ci_high
    if verdict == "equivalent":
        assert -1 < d.ci_low and d.ci_high < 1


def test_zone_p_is_the_closed_form_and_bonferroni_multiplies_it():
    """Beyond +s: p = 2 (1 - Phi((theta - s) / se)); inside: TOST's max of the two edge
    tests, 2 (1 - Phi(min(s - theta, theta + s) / se)); m members: min(1, m p), the
    interval at level 1 - alpha / m."""
    e = Normal(2.5, 0.5)
    assert stats.decide(e, 1, 1.0).p == pytest.approx(2 * sps.norm.sf(1.5 / 0.5), rel=1e-6)
    e = Normal(0.3, 0.25)
    p = 2 * sps.norm.sf(min(1 - 0.3, 0.3 + 1) / 0.25)
    assert stats.decide(e, -1, 1.0).p == pytest.approx(p, rel=1e-6)
    d4 = stats.decide(e, -1, 1.0, m=4)
    assert d4.p == pytest.approx(4 * p, rel=1e-6) and d4.level == pytest.approx(1 - 0.05 / 4)
    assert d4.ci_high == pytest.approx(0.3 + sps.norm.ppf(1 - 0.05 / 8) * 0.25)
    # Decided exactly when p <= alpha, at any m.
    for m in (1, 2, 5):
        for eff in np.linspace(-3, 3, 25):
            d = stats.decide(Normal(eff, 0.4), -1, 1.0, m=m)
            assert (d.verdict != "undecided") == (d.p <= 0.05 + 1e-9)


def test_all_of_is_the_worst_component_at_a_over_j():
    a, b = Normal(-3.0, 0.5), Normal(-2.0, 0.4)
    both = stats.AllOf((a, b), -1)
    assert both.effect == -2.0
    lo_a, hi_a = a.interval(0.025)
    lo_b, hi_b = b.interval(0.025)
    assert both.interval(0.05) == pytest.approx((max(lo_a, lo_b), max(hi_a, hi_b)))
    assert stats.decide(both, -1, 1.0).verdict == "supported"
    # One component not beyond -s: the intersection is not supported.
    assert stats.decide(stats.AllOf((a, Normal(0.0, 0.2)), -1), -1, 1.0).verdict != "supported"


def test_false_decisions_and_coverage_on_simulated_claims():
    """Skewed differences at n = 20, the truth at 0 (null), 0.5 s (inside) and 2.5 s beyond:
    no supported/contradicted verdict under the null or inside the sesoi beyond 5 % of 150
    samples each, no 'equivalent' beyond it, and the interval holds the truth in >= 88 % (its
    ~94 % with the binomial noise of 150 samples, 3 standard errors)."""
    rng = np.random.default_rng(2)
    big = rng.lognormal(0, 0.8, 1_000_000)
    centre = sps.trim_mean(big, 0.2)
    for theta in (0.0, 0.5, -2.5):
        v, hit = [], []
        for _ in range(150):
            d = (rng.lognormal(0, 0.8, 20) - centre) * 1.5 + theta
            dec = stats.decide(stats.trimmed(d), -1, 1.0)
            v.append(dec.verdict)
            hit.append(dec.ci_low <= theta <= dec.ci_high)
        v = np.array(v)
        if abs(theta) < 1:
            assert np.mean(np.isin(v, ["supported", "contradicted"])) <= 0.05
        else:
            assert not np.isin(v, ["equivalent", "contradicted"]).any()
            assert np.mean(v == "supported") > 0.5
        assert np.mean(hit) >= 0.88


def test_planned_n_is_the_t_approximation_and_reaches_its_power():
    """The smallest n with n >= ((t_(0.975, df) + t_(0.8, df)) sd / (|theta| - s))^2; from a
    large pilot, that n decides a claim of the pilot's effect in about 80 % of samples."""
    rng = np.random.default_rng(3)
    pilot = rng.normal(-2.0, 2.0, 400)
    est, se = stats.trimmed_stats(pilot)
    sd = se * math.sqrt(400) * math.sqrt(399 / sps.chi2.ppf(0.2, 399))
    n = stats.planned_n(pilot, 1.0)
    q = lambda k: sps.t.ppf(0.975, k - 2 * (k // 5) - 1) + sps.t.ppf(0.8, k - 2 * (k // 5) - 1)  # noqa: E731
    assert n >= (q(n) * sd / (abs(est) - 1.0)) ** 2 > (n - 1) * (q(n - 1) / q(n)) ** 2 - 1e-9
    got = [
        stats.decide(stats.trimmed(rng.normal(-2.0, 2.0, n)), -1, 1.0).verdict == "supported"
        for _ in range(150)
    ]
    assert 0.7 <= np.mean(got) <= 0.95
    edge = rng.normal(0, 1, 10)
    edge = edge - stats.trimmed_stats(edge)[0] + 1.0  # the pilot's effect on the edge +s
    assert stats.planned_n(edge, 1.0, n_max=77) == 77
    assert stats.planned_n(rng.normal(0, 0.01, 30), 1.0) == 10  # clearly equivalent: n_min


def test_coincide():
    a = np.array([[1.0, 2.0], [3.0, np.nan]])
    assert stats.coincide(a, a + 1e-14) == pytest.approx(1e-14, rel=0.5)
    assert np.isnan(stats.coincide(a, a + 1e-3))
    b = a.copy()
    b[1, 1] = 4.0
    assert np.isnan(stats.coincide(a, b))  # a different NaN pattern


def test_partial_eta2_with_blocks_by_hand():
    """Balanced loss x mass x trial: with the trial levels removed, the loss sum of squares
    is (sum (x - x_bar) y)^2 / sum (x - x_bar)^2, the residual the rest."""
    rng = np.random.default_rng(4)
    loss, mass, trial = (g.ravel() for g in np.meshgrid([0.05, 0.1, 0.15], [5.25, 5.74], range(6)))
    y = 40 * loss + 0.5 * mass + 3 * trial + rng.normal(0, 0.3, loss.size)
    eta = stats.partial_eta2(y, np.column_stack([loss, mass]), trial)
    D = np.eye(6)[trial]
    X = np.column_stack([D, loss, mass])
    res = y - X @ np.linalg.lstsq(X, y, rcond=None)[0]
    xc = loss - loss.mean()
    ss = (xc @ y) ** 2 / (xc @ xc)
    assert eta[0] == pytest.approx(ss / (ss + res @ res))
    assert 0 < eta[1] < eta[0] < 1


# ---------------------------------------------------------------- the design
def test_the_shipped_design_parses_and_covers_both_worlds():
    d = load_design()
    assert d.seed != d.pilot_seed
    for c in d.claims:
        assert c.n <= d.experiments[c.experiment].design
    ids = {c.id: c for c in d.claims}
    for table in ("t3", "t4", "t5", "t7"):
        assert any(i.startswith(table) and "paper" in c.worlds for i, c in ids.items())
    assert {c.experiment for c in d.claims if c.timing} == {
        "timing_table4",
        "timing_table5",
        "timing_table7",
    }
    # No text of a claim that is not about time says "time" (the timing rows are told apart
    # by that word).
    for c in d.claims:
        assert ("time" in c.claim.lower()) == (c.timing or c.metric == "tc_time_s")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda doc: doc["claims"][0].update(sesoi=-1), "sesoi=-1"),
        (lambda doc: doc["claims"][0].update(kind="guess"), "kind=guess"),
        (lambda doc: doc["claims"][0].update(n=10**6), "n=1000000"),
        (lambda doc: doc["claims"][0].update(colour="red"), "unknown keys ['colour']"),
        (lambda doc: doc["claims"].append(dict(doc["claims"][0])), "unique id"),
    ],
)
def test_a_bad_design_is_one_line(edit, message):
    from importlib.resources import files

    import yaml

    doc = yaml.safe_load(files("stbphd_cli.conf").joinpath("claims.yaml").read_text())
    edit(doc)
    with pytest.raises(DesignError, match=message.replace("[", r"\[")) as e:
        parse(doc)
    assert "\n" not in str(e.value)


# ---------------------------------------------------------------- claims on known data
BASE = {
    "controller": "none",
    "world": "ideal",
    "prediction": "force",
    "seed": 0,
    "reference": "dead_reckoning",
    "reference_init": "prior",
    "compensation": "pseudo_measurement",
    "reweight": "False",
    "knob": "",
    "gamma": 0.7,
    "loss": 0.05,
    "mass": 29.25,
    "meat": "sim_cut",
    "run_dir": "r",
}
METRICS = ("ospa_pct", "gospa_cm", "atcd_pct", "mean_error_cm", "track_loss")


def frame(tag: str, arms: list[dict], n: int = 30, seed: int = 0) -> pd.DataFrame:
    """Summaries of `arms` on n shared trials: each arm a dict of key columns and
    metric -> f(trial) (or a constant)."""
    out = []
    for arm in arms:
        for t in range(n):
            row = {**BASE, "tag": tag, "trial": t}
            row.update({k: (v(t) if callable(v) else v) for k, v in arm.items()})
            out.append(row)
    return with_settings(pd.DataFrame(out))


def design_of(ids: list[str], n: int = 30):
    d = load_design()
    claims = tuple(c.__class__(**{**c.__dict__, "n": n}) for c in d.claims if c.id in ids)
    exps = {
        k: e.__class__(**{**e.__dict__, "design": max(e.design, n)})
        for k, e in d.experiments.items()
    }
    return d.__class__(d.alpha, d.seed, d.pilot_seed, exps, claims)


def table4_arms(shift: float, noise: np.ndarray) -> list[dict]:
    """STB-PHD `shift` OSPA points from the baselines, LMB and TPMBM identical."""
    common = lambda t: 15 + 3 * np.sin(t)  # noqa: E731
    arms = [{"filter": "stb_phd", "ospa_pct": lambda t: common(t) + shift + noise[t]}]
    for name in ("lmb", "tpmbm", "phd_ha", "smc_phd"):
        for pred in ("force", "kinematic"):
            jitter = {"lmb": 0.0, "tpmbm": 0.0, "phd_ha": 0.1, "smc_phd": 0.2}[name]
            arms.append(
                {
                    "filter": name,
                    "prediction": pred,
                    "ospa_pct": lambda t, j=jitter: common(t) + j * np.cos(t),
                }
            )
    for arm in arms:
        k = {"stb_phd": 0, "lmb": 1, "tpmbm": 1, "phd_ha": 2, "smc_phd": 3}[arm["filter"]]
        for m in METRICS[1:]:
            arm.setdefault(m, lambda t, k=k: 1.0 + 0.1 * np.cos(t + k))
    return arms


@pytest.mark.parametrize(
    "shift, expected", [(-3.0, "supported"), (3.0, "contradicted"), (0.0, "equivalent")]
)
def test_table4_verdicts_and_the_coincident_pair(shift, expected):
    noise = np.random.default_rng(5).normal(0, 0.3, 30)
    rows, notes = all_claims(frame("table4", table4_arms(shift, noise)), design_of(["t4_ospa"]))
    cf = claims_frame(rows)
    # LMB and TPMBM coincide: one row each setting and world, said in a note; m = 3.
    assert len(cf) == 6 and set(cf["verdict"]) == {expected}
    assert cf["claim"].str.contains("MGSTM-LMB = TPMBM Filter").sum() == 2
    assert any("MGSTM-LMB and TPMBM Filter coincide to" in n for n in notes)
    assert (cf["m"] == 3).all()
    assert not cf.duplicated(subset=["setting", "effect", "ci_low", "ci_high", "p"]).any()
    assert set(cf["paper"]) == {"agrees" if expected == "supported" else "disagrees"}


def test_timing_uses_each_trials_fastest_of_its_repeats():
    """Three runs per method; two runs of every baseline are 100x slower on every trial (a
    loaded machine): the per-trial fastest ignores them (a median would not) and the log
    ratio is log(1/20)."""
    arms = []
    for r in range(3):
        arms.append({"filter": "stb_phd", "comp_time_s": 0.001, "run_dir": f"s{r}"})
        slow = 100.0 if r >= 1 else 1.0
        for name in ("lmb", "tpmbm", "phd_ha", "smc_phd"):
            for pred in ("force", "kinematic"):
                arms.append(
                    {
                        "filter": name,
                        "prediction": pred,
                        "run_dir": f"{name}{r}",
                        "comp_time_s": lambda t, s=slow: 0.02 * s * (1 + 0.01 * np.sin(t)),
                    }
                )
    rows, _ = all_claims(frame("timing_table4", arms, n=12), design_of(["t4_time"], n=12))
    cf = claims_frame(rows)
    assert len(cf) == 8  # 4 methods x 2 settings (one world here); timing rows never merge
    lmb = cf[cf["claim"].str.contains("MGSTM-LMB")]
    assert lmb["effect"].to_numpy() == pytest.approx(np.log(1 / 20), abs=0.01)
    assert (lmb["ci_high"] - lmb["ci_low"] > 0).all()
    # The paper has STB-PHD slower than PHD-HA only: here it is faster than every method.
    phd_ha = cf["claim"].str.contains("PHD-HA")
    assert set(cf[phd_ha]["verdict"]) == {"contradicted"}
    assert set(cf[~phd_ha]["verdict"]) == {"supported"}


def test_timing_pairs_the_methods_within_the_repeat_they_ran_fastest_together():
    """Two repeats; in repeat 0 a slow spell fell on every baseline but not on STB-PHD (a
    spell that began within the trial's turn), in repeat 1 all ran at the same speed: the
    pair comes from repeat 1 (log ratio 0), not from each method's own fastest (log 1/10)."""
    arms = []
    for r, (fast, slow) in enumerate(((0.001, 0.010), (0.002, 0.002))):
        arms.append({"filter": "stb_phd", "comp_time_s": fast, "run_dir": f"s{r}", "repeat": r})
        for name in ("lmb", "tpmbm", "phd_ha", "smc_phd"):
            for pred in ("force", "kinematic"):
                t = {"comp_time_s": lambda i, s=slow: s * (1 + 0.01 * np.sin(i)), "repeat": r}
                arms.append({"filter": name, "prediction": pred, "run_dir": f"{name}{r}", **t})
    rows, _ = all_claims(frame("timing_table4", arms, n=12), design_of(["t4_time"], n=12))
    cf = claims_frame(rows)
    assert cf["effect"].to_numpy() == pytest.approx(0.0, abs=0.02)
    assert set(cf["verdict"]) == {"equivalent"}


def test_optimum_is_one_intersection_claim():
    noise = np.random.default_rng(6).normal(0, 0.3, (5, 30))
    g_star = paper_gamma_star()
    arms = [
        {
            "filter": "stb_phd",
            "gamma": g,
            "ospa_pct": lambda t, g=g, i=i: 15 - 4 * (g == g_star) + noise[i, t],
        }
        for i, g in enumerate((0.0, 0.3, 0.5, 0.7, 1.0))
    ]
    cf = claims_frame(all_claims(frame("table5", arms), design_of(["t5_optimum"]))[0])
    assert len(cf) == 1 and cf["verdict"].iloc[0] == "supported"
    assert cf["estimand"].iloc[0] == "all_of" and "γ = 0 and γ = 1" in cf["claim"].iloc[0]


def test_trend_within_trials_and_stability():
    """OSPA = 10 + 40 loss + 3 trial effect: +4 points over 5-15 % within every trial; the
    track loss does not change (equivalent within 0.05)."""
    rng = np.random.default_rng(7)
    arms = [
        {
            "filter": "stb_phd",
            "loss": lo,
            "mass": m,
            "ospa_pct": lambda t, lo=lo: 10 + 40 * lo + 3 * np.sin(t) + rng.normal(0, 0.3),
            "track_loss": lambda t: 0.01 * rng.random(),
            "mean_error_cm": 1.0,
        }
        for m in (5.25, 5.42, 5.74)
        for lo in (0.05, 0.10, 0.15)
    ]
    rows, _ = all_claims(frame("table7", arms), design_of(["t7_loss_ospa", "t7_stable"]))
    cf = claims_frame(rows).set_index("claim")
    ospa = cf.filter(like="OSPA", axis=0).iloc[0]
    assert ospa["verdict"] == "supported" and ospa["effect"] == pytest.approx(4.0, abs=0.3)
    assert "partial η² with trial blocks: loss" in ospa["note"] and ospa["m"] == 2
    assert cf.filter(like="stable", axis=0)["verdict"].iloc[0] == "equivalent"


def test_tally_and_mismatch_map_count_every_verdict():
    cf = pd.DataFrame(
        {
            "claim": [
                "mismatch OSPA: γ = 0.7 lower than γ = 0",
                "mismatch OSPA: γ = 1 lower than γ = 0",
            ]
            * 2
            + ["table4 OSPA: x"],
            "setting": [
                "world=ideal, knob a",
                "world=ideal, knob a",
                "world=ideal, knob b",
                "world=ideal, knob b",
                "s",
            ],
            "verdict": ["supported", "undecided", "equivalent", "contradicted", "supported"],
            "effect": [-2.0, -0.5, 0.1, 3.0, -2.0],
            "ci_low": [-3.0, -2.0, -0.5, 2.0, -3.0],
            "ci_high": [-1.5, 1.0, 0.5, 4.0, -1.5],
            "unit": "points",
            "track_loss_effect": [0.01, 0.0, 0.0, 0.2, 0.0],
            "paper": ["", "", "", "", "agrees"],
        }
    )
    mm = mismatch_map(cf).set_index("setting")
    assert mm.loc["world=ideal, knob a", ["supported", "undecided"]].tolist() == [1, 1]
    assert mm.loc["world=ideal, knob b", ["equivalent", "contradicted"]].tolist() == [1, 1]
    assert "track loss +0.2" in mm.loc["world=ideal, knob b", "OSPA: γ = 1 lower than γ = 0"]
    assert tally(cf) == (
        "5 claim rows: supported 2, contradicted 1, equivalent 1, undecided 1; of the "
        "paper's claims (1 rows): agrees 1, disagrees 0, open 0"
    )

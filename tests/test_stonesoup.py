"""Cross-check against Stone Soup (a test-only extra, `pip install .[crosscheck]`): our
GM-PHD and Stone Soup's on identical inputs, and our GOSPA against Stone Soup's."""

import datetime

import numpy as np
import pytest

ss = pytest.importorskip("stonesoup")

from stonesoup.metricgenerator.ospametric import GOSPAMetric  # noqa: E402
from stonesoup.types.array import StateVector  # noqa: E402
from stonesoup.types.state import State  # noqa: E402

from stbphd_cli.crosscheck import stonesoup_gm_phd  # noqa: E402
from stbphd_cli.filters import run_filter  # noqa: E402
from stbphd_cli.pipeline.single import trial_inputs  # noqa: E402
from stbphd_cli.scoring.metrics import gospa  # noqa: E402


@pytest.mark.parametrize("cap_weights, tol", [(False, 1e-6), (True, 1e-5)])
@pytest.mark.parametrize("clutter", [0.0, 2.0])
def test_gm_phd_matches_stone_soup(make_cfg, clutter, cap_weights, tol):
    """Same estimates, same steps without an estimate. With Stone Soup's predictor, updater
    and reducer but the merge of Vo & Ma's Table II (no weight cap): positions within 1e-6 m
    (measured 2e-16 m without clutter, 6e-10 m with). Stone Soup's stock reducer caps a
    merged weight at 1, which shifts the next step's missed-detection weight from
    (1 - p_D) / p_D to (1 - p_D): within 1e-5 m (measured 2.5e-6 m)."""
    ov = ("loss=0", "filter.birth_weight=0", f"sensor.clutter_rate={clutter}")
    cfg = make_cfg("filter=gm_phd", "filter.extract=threshold", *ov)  # Vo & Ma's extraction
    i = trial_inputs(cfg, 0)
    meas, filt, model, m0, P0 = i.meas, i.filt, i.model, i.m0, i.P0
    ours = run_filter(filt, model, meas, m0, P0).est[:, 0]
    theirs = stonesoup_gm_phd(
        model,
        meas,
        m0,
        P0,
        filt.p_detect,
        filt.kappa,
        filt.merge_threshold,
        filt.max_components,
        filt.prune_threshold,
        cap_weights,
    )
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(theirs))
    np.testing.assert_allclose(ours, theirs, atol=tol)


@pytest.mark.parametrize("seed", range(20))
def test_gospa_matches_stone_soup(seed):
    rng = np.random.default_rng(seed)
    X, Y = rng.normal(size=(rng.integers(0, 5), 3)), rng.normal(size=(rng.integers(0, 5), 3))
    c, p = 1.5, 2.0
    if len(X) == len(Y) == 0:  # Stone Soup needs a timestamp from at least one state
        assert gospa(X, Y, c, p) == 0.0
        return
    t = datetime.datetime(2026, 1, 1)
    metric = GOSPAMetric(c=c, p=p)
    res, _ = metric.compute_gospa_metric(
        [State(StateVector(x), timestamp=t) for x in X],
        [State(StateVector(y), timestamp=t) for y in Y],
    )
    assert gospa(X, Y, c, p) == pytest.approx(res.value["distance"], rel=1e-9, abs=1e-12)

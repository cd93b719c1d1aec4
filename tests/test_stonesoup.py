"""Cross-check against Stone Soup (a test-only extra, `pip install .[crosscheck]`): our
GM-PHD and Stone Soup's on identical inputs, and our GOSPA against Stone Soup's."""

import datetime

import numpy as np
import pytest

ss = pytest.importorskip("stonesoup")

from stonesoup.base import Property  # noqa: E402
from stonesoup.hypothesiser.distance import DistanceHypothesiser  # noqa: E402
from stonesoup.hypothesiser.gaussianmixture import GaussianMixtureHypothesiser  # noqa: E402
from stonesoup.measures import Mahalanobis  # noqa: E402
from stonesoup.metricgenerator.ospametric import GOSPAMetric  # noqa: E402
from stonesoup.mixturereducer.gaussianmixture import GaussianMixtureReducer  # noqa: E402
from stonesoup.models.control.linear import LinearControlModel  # noqa: E402
from stonesoup.models.measurement.linear import LinearGaussian  # noqa: E402
from stonesoup.models.transition.linear import LinearGaussianTransitionModel  # noqa: E402
from stonesoup.predictor.kalman import KalmanPredictor  # noqa: E402
from stonesoup.types.array import CovarianceMatrix, StateVector  # noqa: E402
from stonesoup.types.detection import Detection  # noqa: E402
from stonesoup.types.mixture import GaussianMixture as SsMixture  # noqa: E402
from stonesoup.types.state import State, TaggedWeightedGaussianState  # noqa: E402
from stonesoup.updater.kalman import KalmanUpdater  # noqa: E402
from stonesoup.updater.pointprocess import PHDUpdater  # noqa: E402

from stbphd_cli.filters.base import run_filter  # noqa: E402
from stbphd_cli.metrics import gospa  # noqa: E402
from stbphd_cli.scenario import control_input, sense, simulate, trial_rngs  # noqa: E402
from stbphd_cli.trial import build_filter, prior  # noqa: E402


class FixedLinear(LinearGaussianTransitionModel):
    """x' = F x + w, w ~ N(0, Q), with our F and Q."""

    F: np.ndarray = Property(doc="transition matrix")
    Q: np.ndarray = Property(doc="process noise")

    @property
    def ndim_state(self):
        return self.F.shape[0]

    def matrix(self, **kwargs):
        return self.F

    def covar(self, **kwargs):
        return CovarianceMatrix(self.Q)


def stonesoup_gm_phd(model, meas, m0, P0, p_d, kappa, merge, cap, prune):
    t0 = datetime.datetime(2026, 1, 1)
    dt = datetime.timedelta(seconds=model.tau)
    predictor = KalmanPredictor(FixedLinear(F=model.F, Q=model.Q),
                                control_model=LinearControlModel(control_matrix=model.B,
                                                                 control_noise=np.zeros((3, 3))))
    mm = LinearGaussian(ndim_state=6, mapping=(0, 1, 2), noise_covar=model.R)
    updater = KalmanUpdater(mm)
    hyp = GaussianMixtureHypothesiser(
        DistanceHypothesiser(predictor, updater, measure=Mahalanobis(), missed_distance=1e9),
        order_by_detection=True)
    phd = PHDUpdater(updater, clutter_spatial_density=kappa, prob_detection=p_d, prob_survival=1.0)
    reducer = GaussianMixtureReducer(prune_threshold=prune, merge_threshold=merge,
                                     max_number_components=cap)
    comps = [TaggedWeightedGaussianState(StateVector(m0), CovarianceMatrix(P0), weight=1.0, tag="t",
                                         timestamp=t0)]
    u = control_input(meas.force, model.mass)
    out = []
    for k in range(meas.available.size):
        t = t0 + (k + 1) * dt
        dets = {Detection(StateVector(z), timestamp=t, measurement_model=mm) for z in meas.observations(k)}
        hypotheses = hyp.hypothesise(comps, dets, t, control_input=State(StateVector(u[k]), timestamp=t))
        upd = phd.update(hypotheses)
        comps = list(reducer.reduce(list(upd)))
        best = max(comps, key=lambda c: c.weight)
        out.append(np.asarray(best.state_vector, dtype=float).ravel()[:3] if best.weight > 0.5 else np.full(3, np.nan))
    return np.array(out)


@pytest.mark.parametrize("clutter", [0.0, 2.0])
def test_gm_phd_matches_stone_soup(make_cfg, clutter):
    """Same estimates, same steps without an estimate, positions within 1e-5 m. Measured:
    the largest difference is ~2.5e-6 m; it enters at steps where one library merges the
    light missed-detection component into the detected one and the other keeps it apart
    (Stone Soup merges sequentially against the running merged component, caps merged weights
    at 1 and floors zero weights at eps; we follow Vo & Ma's Table II)."""
    tol = 1e-5
    cfg = make_cfg("filter=gm_phd", "loss=0", "filter.birth_weight=0", f"sensor.clutter_rate={clutter}")
    rngs = trial_rngs(0, 0)
    truth = simulate(cfg, rngs)
    meas = sense(truth, cfg, rngs)
    filt, model = build_filter(cfg, truth.meat.mass)
    m0, P0 = prior(cfg, truth, rngs["filter"])
    ours = run_filter(filt, model, meas, m0, P0).est[:, 0]
    theirs = stonesoup_gm_phd(model, meas, m0, P0, filt.p_detect, filt.kappa, filt.merge_threshold,
                              filt.max_components, filt.prune_threshold)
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
    res, _ = metric.compute_gospa_metric([State(StateVector(x), timestamp=t) for x in X],
                                         [State(StateVector(y), timestamp=t) for y in Y])
    assert gospa(X, Y, c, p) == pytest.approx(res.value["distance"], rel=1e-9, abs=1e-12)

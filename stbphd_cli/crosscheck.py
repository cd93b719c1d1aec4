"""Stone Soup's GM-PHD on our CoG model: the reference for the cross-check test
(tests/test_stonesoup.py) and the benchmark (scripts/bench_filters.py). Stone Soup is the
`[crosscheck]` extra: only those two import this module, never the rest of the package."""

import datetime

import numpy as np
from stonesoup.base import Property
from stonesoup.hypothesiser.distance import DistanceHypothesiser
from stonesoup.hypothesiser.gaussianmixture import GaussianMixtureHypothesiser
from stonesoup.measures import Mahalanobis
from stonesoup.mixturereducer.gaussianmixture import GaussianMixtureReducer
from stonesoup.models.control.linear import LinearControlModel
from stonesoup.models.measurement.linear import LinearGaussian
from stonesoup.models.transition.linear import LinearGaussianTransitionModel
from stonesoup.predictor.kalman import KalmanPredictor
from stonesoup.types.array import CovarianceMatrix, StateVector
from stonesoup.types.detection import Detection
from stonesoup.types.state import State, TaggedWeightedGaussianState
from stonesoup.updater.kalman import KalmanUpdater
from stonesoup.updater.pointprocess import PHDUpdater

from stbphd_cli.streams import control_input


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


class UncappedReducer(GaussianMixtureReducer):
    """Stone Soup's reducer with the merge of Vo & Ma (2006, Table II): Stone Soup's
    merge_components caps a merged weight at 1 (`if weight_sum > 1: weight_sum = 1`), a
    heuristic of its own that changes the next step's missed-detection weight (the whole
    2.5e-6 m difference of the stream cross-check comes from it; measured)."""

    def merge_components(self, component_1, component_2):
        w = component_1.weight + component_2.weight
        w1, w2 = component_1.weight / w, component_2.weight / w
        d = component_1.mean - component_2.mean
        return TaggedWeightedGaussianState(
            state_vector=component_1.mean * w1 + component_2.mean * w2,
            covar=component_1.covar * w1 + component_2.covar * w2 + d * d.T * w1 * w2,
            weight=w,
            tag=component_1.tag,
            timestamp=component_1.timestamp,
        )


def stonesoup_gm_phd(model, meas, m0, P0, p_d, kappa, merge, cap, prune, cap_weights=True):
    """Stone Soup GM-PHD over a loss-free stream; the heaviest component's position per step
    (NaN when its weight is <= 0.5), as our extraction does. cap_weights=False: Stone Soup's
    filter with the uncapped Vo & Ma merge (UncappedReducer)."""
    t0 = datetime.datetime(2026, 1, 1)
    dt = datetime.timedelta(seconds=model.tau)
    predictor = KalmanPredictor(
        FixedLinear(F=model.F, Q=model.Q),
        control_model=LinearControlModel(control_matrix=model.B, control_noise=np.zeros((3, 3))),
    )
    mm = LinearGaussian(ndim_state=6, mapping=(0, 1, 2), noise_covar=model.R)
    updater = KalmanUpdater(mm)
    hyp = GaussianMixtureHypothesiser(
        DistanceHypothesiser(predictor, updater, measure=Mahalanobis(), missed_distance=1e9),
        order_by_detection=True,
    )
    phd = PHDUpdater(updater, clutter_spatial_density=kappa, prob_detection=p_d, prob_survival=1.0)
    reducer = (GaussianMixtureReducer if cap_weights else UncappedReducer)(
        prune_threshold=prune, merge_threshold=merge, max_number_components=cap
    )
    comps = [
        TaggedWeightedGaussianState(
            StateVector(m0), CovarianceMatrix(P0), weight=1.0, tag="t", timestamp=t0
        )
    ]
    u = control_input(meas.force, model.mass)
    out = []
    for k in range(meas.available.size):
        t = t0 + (k + 1) * dt
        dets = {
            Detection(StateVector(z), timestamp=t, measurement_model=mm)
            for z in meas.observations(k)
        }
        hypotheses = hyp.hypothesise(
            comps, dets, t, control_input=State(StateVector(u[k]), timestamp=t)
        )
        upd = phd.update(hypotheses)
        comps = list(reducer.reduce(list(upd)))
        best = max(comps, key=lambda c: c.weight, default=None)
        ok = best is not None and best.weight > 0.5
        out.append(
            np.asarray(best.state_vector, dtype=float).ravel()[:3] if ok else np.full(3, np.nan)
        )
    return np.array(out)

"""The compiled TPMBM chunk kernel (filters/compiled/tpmbm.py) against its Python reference
(tpmbm.TpmbmReference, the recursion stepped in Python), and the properties every chunk
kernel keeps (independent of chunking and threads; one call per stream = one call per step).

Tolerance: the kernel does the reference's operations in its order, so the numbers agree
to the contracting filter's rounding bound of the golden runs (50 eps a step, contraction 10,
safety 10: 1.1e-12 relative) times the exp amplification of a log-weight of magnitude <= 700
(tests/test_compiled_lmb.py's derivation): RTOL = 1e-10 of each quantity's scale.
"""

import numpy as np
import pytest
from chunk_oracle import (
    assert_independent_of_chunk_and_threads,
    assert_stream_equals_steps,
    chunk,
    run_kernel,
)

RTOL = 1e-10
B = 5
STREAMS = {
    "default": (),
    "loss-clutter": ("loss=0.2", "sensor.clutter_rate=1.0"),
    "missed": ("sensor.p_detect=0.7", "filter.p_detect=0.8"),
    "outages": ("dropout=burst", "loss=0.5"),
    "kinematic": ("filter.prediction=kinematic",),
    "capacity": ("sensor.clutter_rate=2.0", "filter.max_hypotheses=2", "filter.max_bernoullis=3"),
}


def close(got, want, what):
    got, want = np.asarray(got, float), np.asarray(want, float)
    scale = np.nanmax(np.abs(want), initial=1e-300)
    np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale, err_msg=what)


@pytest.mark.parametrize("name", sorted(STREAMS))
def test_kernel_equals_the_python_reference(make_cfg, name):
    """Each step's estimates, their count and the estimate's covariance, for every trial,
    equal the Python reference's stepped over the trial's own stream."""
    c = chunk(make_cfg, "tpmbm", ("T=4.0", *STREAMS[name]), range(B))
    _, out = run_kernel(c)
    ref = c.filt.reference
    several = 0
    for b in range(B):
        meas, u = c.metas[b], c.inp.u[b]
        s = ref.init(c.m0[b], c.P0)
        for k in range(meas.available.size):
            s, o = ref.step(s, u[k] if meas.available[k] else None, meas.observations(k))
            n = o.est.shape[0]
            assert out.n_est[b, k] == n, (b, k)
            close(out.est[b, k, :n], o.est, f"est {b} {k}")
            if n:
                close(out.est_cov[b, k], o.est_cov, f"cov {b} {k}")
            several = max(several, len(s.hyps))
    assert several >= 2  # the streams exercise the hypothesis enumeration


@pytest.mark.parametrize("name", ["loss-clutter", "outages"])
def test_independent_of_chunking_threads_and_calls(make_cfg, name):
    c = chunk(make_cfg, "tpmbm", ("T=3.0", *STREAMS[name]), range(6))
    assert_independent_of_chunk_and_threads(c)
    assert_stream_equals_steps(c)

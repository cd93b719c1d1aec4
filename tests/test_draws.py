"""The counter-based generator (draws.py): Philox4x32-10's known answers, the laws of its
uniform, normal, gamma and Poisson draws, and the property the pipeline relies on: a trial's
numbers depend only on (seed, trial, stream), not on the chunk they are drawn in."""

import numpy as np
import pytest
from numba import njit
from scipy import stats

from stbphd_cli import draws
from stbphd_cli.draws import philox


@njit
def _philox(k0, k1, c0, c1, c2, c3):
    return philox(k0, k1, c0, c1, c2, c3)


@pytest.mark.parametrize(
    "key, ctr, want",
    [  # Random123's known-answer vectors (kat_vectors, philox4x32_10)
        ((0, 0), (0, 0, 0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
        ((0xFFFFFFFF,) * 2, (0xFFFFFFFF,) * 4, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
        (
            (0xA4093822, 0x299F31D0),
            (0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344),
            (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1),
        ),
    ],
)
def test_philox_known_answers(key, ctr, want):
    got = _philox(*(np.uint64(x) for x in (*key, *ctr)))
    assert tuple(int(x) for x in got) == want


def test_laws_of_the_draws():
    trials = np.arange(400)
    u = draws.uniform(7, trials, "sensor.detect", 250).ravel()
    z = draws.normal(7, trials, "sensor.force", 250).ravel()
    assert stats.kstest(u, "uniform").pvalue > 1e-3 and 0 <= u.min() and u.max() < 1
    assert stats.kstest(z, "norm").pvalue > 1e-3
    g = draws.gamma(7, trials, "sensor.camera", 2.0, 50).ravel()
    assert stats.kstest(g, "gamma", args=(2.0,)).pvalue > 1e-3
    for lam in (0.3, 4.0, 80.0):  # inversion below 30, PTRS above
        p = draws.poisson(7, trials, "sensor.clutter_count", lam, 50).ravel()
        assert abs(p.mean() - lam) < 5 * np.sqrt(lam / p.size)
        assert abs(p.var() / lam - 1) < 0.05


def test_a_trial_draws_the_same_numbers_in_any_chunk():
    whole = draws.normal(3, np.arange(50), "sensor.force", (10, 3))
    alone = draws.normal(3, np.array([17]), "sensor.force", (10, 3))
    np.testing.assert_array_equal(whole[17], alone[0])
    shuffled = draws.normal(3, np.array([40, 17, 2]), "sensor.force", (10, 3))
    np.testing.assert_array_equal(shuffled[1], alone[0])


def test_streams_seeds_and_trials_are_independent():
    a = draws.normal(3, np.arange(300), "sensor.force", 40).ravel()
    for other in (
        draws.normal(3, np.arange(300), "sensor.torque", 40),
        draws.normal(4, np.arange(300), "sensor.force", 40),
        draws.normal(3, np.arange(1, 301), "sensor.force", 40),
    ):
        assert abs(np.corrcoef(a, other.ravel())[0, 1]) < 4 / np.sqrt(a.size)


def test_seed_range_is_checked():
    with pytest.raises(ValueError, match="seed"):
        draws.key(2**64)
    with pytest.raises(KeyError):
        draws.stream("no.such.stream")

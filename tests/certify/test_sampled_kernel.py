"""The compiled period map and worst-case sums (C) against numpy, the numba kernels they replaced, and
their portable build: the median's selection is a stable sort's, the map is numba's bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from ebvs_cert.certify.sampled_kernel import median_index

#: Relative closeness of two window values that counts as a tie (as the kernel is called with).
TIE = 1e-9


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5, 7])
def test_median_index_is_the_stable_sorts(m):
    rng = np.random.default_rng(m)
    for trial in range(300):
        w = rng.choice([-1.0, 0.0, 0.5, 2.0], size=m) if trial % 3 == 0 else rng.normal(size=m)
        if trial % 7 == 0:
            w[rng.integers(m)] = np.nan  # NaN sorts last, as numpy's
        order = np.argsort(w, kind="mergesort")
        idx, tie = median_index(np.concatenate([w, [9.0, 9.0]]), m, TIE)  # only w[:m] counts
        assert idx == order[m // 2]
        if not np.isnan(w).any():
            scale = max(1e-12, float(np.max(np.abs(w))))
            assert tie == bool(np.any(np.diff(w[order]) <= TIE * scale))


def _map_args(setup, switch, sharp, m):
    from ebvs_cert.certify.sampled import HIGH_GAIN, TIE_TOL

    st = setup.replace(control={"switch": switch})
    pl, c = st.plant, st.control
    pf = np.array([pl.p1_fwd, pl.p2_fwd, pl.p3_fwd])
    pb = np.array([pl.p1_bwd, pl.p2_bwd, pl.p3_bwd])
    steps = round(st.orbit.period / c.dt)
    return (steps, c.dt, m, pf, pb, st.orbit.a, st.orbit.omega, c.K, pl.beta, switch == "reference", sharp,
            0.9, TIE_TOL, HIGH_GAIN, pf * 1.03, pb)


@pytest.mark.parametrize("switch,sharp,m", [("v_hat", False, 3), ("reference", False, 3), ("reference", True, 5),
                                           ("v_hat", True, 1)])
def test_period_map_is_the_numba_kernels_bit_for_bit(paper, switch, sharp, m):
    """Every output of the C period map equals the numba kernel's it replaced, bit for bit, at several phases
    (the law on a plant-parameter error and a saturating limit, so that every branch is taken)."""
    from ebvs_cert.certify.sampled import SampledLoop
    from ebvs_cert.certify.sampled_kernel import period_map

    from .numba_period_map import period_map as numba_map

    loop = SampledLoop(paper.replace(control={"switch": switch}), median=m)
    args = _map_args(paper, switch, sharp, m)
    for phase in (0.0, 0.0011, 0.0042):
        z0 = loop.initial_state(phase)
        got = period_map(phase, z0, *args)
        want = numba_map(phase, z0, *args)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)


def test_peak_sums_are_the_numba_kernels(paper):
    """The C worst-case sums against the numba kernels' (those multiplied through BLAS: equal to rounding)."""
    from ebvs_cert.certify.peak_sums import _peak_rows, _responses
    from ebvs_cert.certify.sampled import SampledLoop

    from .numba_period_map import _peak_rows as numba_rows
    from .numba_period_map import _responses as numba_responses

    orb = SampledLoop(paper).analyse(0.0)
    A, B = np.ascontiguousarray(orb.A), np.ascontiguousarray(orb.B)
    G, G0 = _responses(A, B), numba_responses(A, B)
    np.testing.assert_allclose(G, G0, rtol=1e-12, atol=1e-12 * np.max(np.abs(G0)))
    d, C = np.array([1e-3, 2e-3]), np.eye(A.shape[1])[:2].copy()
    for k0, k1 in ((0, 7), (150, 153)):
        got, want = _peak_rows(A, G0, d, C, 1e-6, 400, k0, k1), numba_rows(A, G0, d, C, 1e-6, 400, k0, k1)
        np.testing.assert_allclose(got[0], want[0], rtol=1e-11)
        np.testing.assert_allclose(got[1], want[1], rtol=1e-9)
        assert got[2] == want[2]


def test_portable_certify_kernels_are_the_native_ones(paper, monkeypatch):
    """The certificate's kernels built for this processor and portably give the same map, bit for bit."""
    from ebvs_cert.certify import sampled_kernel
    from ebvs_cert.certify.kernels import library
    from ebvs_cert.certify.sampled import SampledLoop

    native, portable = library(True), library(False)
    assert native._name != portable._name
    args = _map_args(paper, "v_hat", False, 3)
    z0 = SampledLoop(paper).initial_state(0.002)
    outs = []
    for lib in (native, portable):
        monkeypatch.setattr(sampled_kernel, "library", lambda native=True, _lib=lib: _lib)
        outs.append(sampled_kernel.period_map(0.002, z0, *args))
    for g, w in zip(*outs):
        np.testing.assert_array_equal(g, w)


def test_a_median_beyond_the_compiled_maps_is_refused_clearly(paper):
    from ebvs_cert.certify.sampled import SampledLoop
    from ebvs_cert.exceptions import ConfigError

    with pytest.raises(ConfigError, match="medians of up to 63"):
        SampledLoop(paper, median=65)

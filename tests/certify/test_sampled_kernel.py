"""The compiled period map's pieces against numpy: the median's selection is a stable sort's."""

from __future__ import annotations

import numpy as np
import pytest

from ebvs_cert.certify.sampled_kernel import _median_index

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
        idx, tie = _median_index(np.concatenate([w, [9.0, 9.0]]), m, TIE)  # only w[:m] counts
        assert idx == order[m // 2]
        if not np.isnan(w).any():
            scale = max(1e-12, float(np.max(np.abs(w))))
            assert tie == bool(np.any(np.diff(w[order]) <= TIE * scale))

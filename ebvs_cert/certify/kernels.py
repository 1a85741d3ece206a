"""The sampled loop's compiled kernels (:file:`kernels.c`), loaded with ctypes.

The period map (:mod:`.sampled_kernel`), the worst-case sums (:mod:`.peak_sums`) and the
products and recursions of the discrete certificate's construction (:mod:`.discrete`; its
proof stays the independent re-check in numpy) are C,
built on first use for this processor and cached (:func:`ebvs_cert.ckernels.build_kernels`),
so a ``certify`` imports no JIT compiler and its first run after an install costs a build of
a fraction of a second. Each operation is rounded as written (``-ffp-contract=off``); the
tests check the period map bit for bit against the numba kernel it replaced and against the
Python step of :class:`~ebvs_cert.certify.sampled.SampledLoop`, and the portable build
against the native one.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..ckernels import load_kernels

__all__ = ["library"]

_SOURCE = Path(__file__).with_name("kernels.c")
_P = ctypes.c_void_p
_L = ctypes.c_long
_D = ctypes.c_double
_SIGNATURES: dict[str, tuple[list[Any], Any]] = {
    "ebvs_period_map": ([_D, _P, _L, _D, _L, _P, _P, _D, _D, _D, _D, ctypes.c_int, ctypes.c_int, _D, _D, _D, _P, _P,
                         _P, _P, _P, _P, _P, _P, _P, _P, _P], _L),
    "ebvs_responses": ([_P, _P, _L, _L, _L, _P, _P], None),
    "ebvs_peak_rows": ([_P, _P, _P, _P, _L, _L, _L, _L, _D, _L, _L, _L, _P, _P, _P], _L),
    "ebvs_law_and_gradient": ([_D, _D, _D, _D, _D, _D, _D, _D, _D, _P], None),
    "ebvs_median_index": ([_P, _L, _D, _P], _L),
    "ebvs_monodromy": ([_P, _L, _L, _D, _P, _P], None),
    "ebvs_gramian": ([_P, _L, _L, _D, _P, _P, _P], None),
    "ebvs_backward_sequence": ([_P, _L, _L, _D, _P, _P, _P, _P], None),
}


@lru_cache(maxsize=2)
def library(native: bool = True) -> Any:
    """The kernels' library, built on first use.

    Parameters
    ----------
    native : bool
        The build for this processor (True) or the portable one.

    Returns
    -------
    ctypes.CDLL

    Raises
    ------
    CodegenError
        If it cannot be built or loaded.
    """
    return load_kernels(_SOURCE, _SIGNATURES, native)

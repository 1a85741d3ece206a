"""The count-to-estimate constants alpha_q, alpha_l of a loop: given, calibrated or from Theorem 1.

Theorem 1's constants of a setup are derived once (sympy, :func:`~.estimator.theoretical_alphas`)
and kept in the result cache (:func:`~ebvs_cert.cache.cached_result`, keyed by the patterns,
kernels, camera, orbit and window, the package's source and the libraries' versions), so a
simulation that asks for them again loads no symbolic stack.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> resolve_alphas(paper_setup(), alpha_q=2.0, alpha_l=3.0)
(2.0, 3.0)
"""

from __future__ import annotations

from collections.abc import Callable

from .. import model as model_pkg
from ..cache import cached_result
from ..setup import Setup

__all__ = ["resolve_alphas", "cached_theoretical_alphas"]

#: The parts of a setup Theorem 1's constants depend on.
_ALPHA_INPUTS = ("pattern_q", "pattern_l", "kernel_q", "kernel_l", "camera", "orbit")


def cached_theoretical_alphas(setup: Setup) -> tuple[float, float]:
    """:func:`~.estimator.theoretical_alphas` of ``setup``, derived once and then read from the cache.

    Parameters
    ----------
    setup : Setup
        Patterns, kernels, camera, orbit and window of the loop.

    Returns
    -------
    tuple of float
        (alpha_q [m^2/s per count], alpha_l [m/s per count]), bit for bit what the derivation gives.
    """
    d = setup.to_dict()
    key = {**{k: d[k] for k in _ALPHA_INPUTS}, "dt": setup.control.dt}
    aq, al = cached_result("theorem1_alphas", key, lambda: list(model_pkg.theoretical_alphas(setup)),
                           valid=_two_numbers)
    return float(aq), float(al)


def _two_numbers(stored: object) -> bool:
    return isinstance(stored, list) and len(stored) == 2 and all(isinstance(v, float) for v in stored)


def resolve_alphas(setup: Setup, alpha_q: float | None = None, alpha_l: float | None = None,
                   fallback: Callable[[], tuple[float, float]] | None = None) -> tuple[float, float]:
    """The count-to-estimate constants of a loop: given, calibrated in the setup, or derived.

    Parameters
    ----------
    setup : Setup
        Its ``control.alpha_q`` / ``alpha_l`` are used where ``alpha_q`` / ``alpha_l`` are None.
    alpha_q, alpha_l : float, optional
        Explicit values, which win.
    fallback : callable, optional
        Gives (alpha_q, alpha_l) for what is still missing (e.g. a calibration run);
        by default Theorem 1's (:func:`cached_theoretical_alphas`).

    Returns
    -------
    tuple of float
        (alpha_q, alpha_l).
    """
    aq = alpha_q if alpha_q is not None else setup.control.alpha_q
    al = alpha_l if alpha_l is not None else setup.control.alpha_l
    if aq is None or al is None:
        tq, tl = (fallback or (lambda: cached_theoretical_alphas(setup)))()
        aq = tq if aq is None else aq
        al = tl if al is None else al
    return aq, al

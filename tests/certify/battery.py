"""A battery of periodic systems with known exact rates (shared by the certificate tests).

Each entry builds a :class:`PeriodicSystem` from sympy text and states where its exact
rate comes from when it is known in closed form (Mathieu from scipy's characteristic
values, a shift of the identity, a conjugated Jordan block).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.special
import sympy as sp

from ebvs_cert.certify.ltv import PeriodicSystem

t = sp.Symbol("t", real=True)


def scalar(a0=-0.1, a1=3.0):
    """a(t) = a0 + a1 cos t: exact rate -a0, exact P(t) ~ exp(-2 a1 sin t)."""
    return PeriodicSystem.from_sympy([[a0 + a1 * sp.cos(t)]], 2 * sp.pi, t=t), -a0


def damped_mathieu(a, q, c):
    """x'' + c x' + (a - 2 q cos 2t) x = 0, period pi. With y = exp(c t / 2) x it is Mathieu's
    equation at a - c^2/4: inside a stability interval of (a_r(q), b_{r+1}(q)) the exact rate is c/2."""
    A = [[0, 1], [-(a - 2 * q * sp.cos(2 * t)), -c]]
    return PeriodicSystem.from_sympy(A, sp.pi, t=t), c / 2


def mathieu_stable_a(q, r, where=0.5):
    """A point inside the r-th stability interval (a_r(q), b_{r+1}(q)) of Mathieu's equation."""
    lo = scipy.special.mathieu_a(r, q)
    hi = scipy.special.mathieu_b(r + 1, q)
    return lo + where * (hi - lo)


def rotated_jordan(rate=0.3, coupling=1.0, w=1.0):
    """x = R(t) z, z' = J z with J = -rate I + coupling (shift): defective, exact rate ``rate``."""
    R = sp.Matrix([[sp.cos(w * t), -sp.sin(w * t), 0], [sp.sin(w * t), sp.cos(w * t), 0], [0, 0, 1]])
    J = sp.Matrix([[-rate, coupling, 0], [0, -rate, coupling], [0, 0, -rate]])
    A = sp.simplify(R * J * R.T + R.diff(t) * R.T)
    A = A.applyfunc(lambda e: sp.expand(sp.expand_trig(e)))
    return PeriodicSystem.from_sympy(A, 2 * sp.pi / w, t=t), rate


def random_trig(n, seed, strength=2.0, rate=0.2, harmonics=2):
    """A0 + sum_k (Ck cos kt + Sk sin kt) with strong variation, shifted to exact rate ``rate``
    (a shift s I moves the rate by s exactly: the shift is from a first Floquet analysis)."""
    from ebvs_cert.certify.ltv import floquet

    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n))
    parts = [sp.Matrix(A0)]
    cos, sin = [], []
    for k in range(1, harmonics + 1):
        cos.append(strength / k * rng.normal(size=(n, n)))
        sin.append(strength / k * rng.normal(size=(n, n)))
        parts += [sp.Matrix(cos[-1]) * sp.cos(k * t), sp.Matrix(sin[-1]) * sp.sin(k * t)]
    A = sum(parts[1:], parts[0])
    # the unshifted rate from the same coefficients (period 2 pi: theta = t), without a second
    # symbolic build; the system returned is built from the sympy matrix
    base = floquet(PeriodicSystem.from_fourier(A0, cos, sin, period=2 * math.pi)).rate
    shift = rate - base
    A = A - shift * sp.eye(n)
    return PeriodicSystem.from_sympy(A, 2 * sp.pi, t=t), None


def markus_yamabe():
    """Frozen-time eigenvalues in the left half plane, yet unstable (exact growth exp(t / 2))."""
    A = [[-1 + sp.Rational(3, 2) * sp.cos(t) ** 2, 1 - sp.Rational(3, 2) * sp.cos(t) * sp.sin(t)],
         [-1 - sp.Rational(3, 2) * sp.sin(t) * sp.cos(t), -1 + sp.Rational(3, 2) * sp.sin(t) ** 2]]
    return PeriodicSystem.from_sympy(A, 2 * sp.pi, t=t), -0.5


def _builders():
    """Name -> builder of (system, exact rate or None), for the stable systems."""
    out = {
        "scalar -0.1 + 3 cos t": scalar,
        "scalar -0.5 + 1 cos t": lambda: scalar(-0.5, 1.0),
        "rotated Jordan 3x3": rotated_jordan,
    }
    for q, r, c in [(2.0, 0, 0.2), (2.0, 1, 0.1), (5.0, 1, 0.3), (0.5, 2, 0.05)]:
        out[f"damped Mathieu q={q} r={r} c={c}"] = (
            lambda q=q, r=r, c=c: damped_mathieu(mathieu_stable_a(q, r) + c * c / 4, q, c))
    for n, seed in [(2, 1), (2, 2), (3, 4)]:
        out[f"random {n}x{n} seed {seed}"] = lambda n=n, seed=seed: random_trig(n, seed)
    out["random 6x6 seed 7"] = lambda: random_trig(6, 7, strength=1.0)
    out["random 8x8 seed 8"] = lambda: random_trig(8, 8, strength=0.7)
    return out


_BUILDERS = _builders()
#: The stable systems' names, known without building any (test parameters at collection).
BATTERY_NAMES = tuple(_BUILDERS)


@functools.cache
def system(name):
    """(system, exact rate or None) of one battery entry or HARD system, built on first use."""
    if name in HARD:
        return random_trig(*HARD[name])
    return _BUILDERS[name]()


def battery():
    """Name -> (system, exact rate or None) for the stable systems (all built)."""
    return {name: system(name) for name in BATTERY_NAMES}


#: Random systems the Lyapunov-ODE route does not certify at 0.95 (not in its battery): their
#: P(t) spans 8 orders of magnitude within one period (|P| from 40 to 2.4e9 at 0.9 of the rate),
#: so with Q = I the proof's remainder needs more sub-intervals than its budget; measured: 3x3
#: seed 3 not certified (53 s), 4x4 seed 5 0.60 of the rate (76 s). The lifted route
#: (ebvs_cert.certify.lifted) certifies both at >= 0.95 in under a second (tests/certify/test_lifted.py).
HARD = {"random 3x3 seed 3": (3, 3), "random 4x4 seed 5": (4, 5)}


def independent_check(sys, cert, points=20_000, h=1e-6):
    """Re-verify a certificate on a dense grid with its own numerics: central differences of
    cert.P(t), A(t) from the system's lambdified matrix. Returns (worst lambda_max of the
    decay matrix relative to sup ||P||, smallest lambda_min of P)."""
    T = sys.period
    ts = (np.arange(points) + 0.5) * T / points
    P = cert.P(ts)
    dP = (cert.P(ts + h) - cert.P(ts - h)) / (2 * h)
    A = np.stack([sys.A(float(x)) for x in ts])  # the lambdified matrix (A_grid would use the Fourier form)
    D = dP + np.swapaxes(A, 1, 2) @ P + P @ A + 2 * cert.alpha * P
    D = 0.5 * (D + np.swapaxes(D, 1, 2))
    scale = float(np.max(np.linalg.norm(P, 2, axis=(1, 2))))
    return float(np.max(np.linalg.eigvalsh(D)[:, -1])) / scale, float(np.min(np.linalg.eigvalsh(P)[:, 0]))


__all__ = ["BATTERY_NAMES", "HARD", "battery", "independent_check", "markus_yamabe", "math", "system"]

"""The paper's analytic claims (Theorem 1, Corollaries 1 and 2), each reproduced and compared.

The simulated experiments (Table 1, Fig. 5) are in :mod:`ebvs_cert.paper.experiments`.
"""

from __future__ import annotations

import sympy as sp

from ..certify.corollaries import corollary1, corollary2
from ..model.estimator import AMAX, CS, DT, FX, NU, NV, VMAX, XDOT, ZS, X, derive_estimator
from ..setup import IssEnvelope, Pattern
from .experiments import fig5a_claims, fig5b_claims, simulation_claims, table1_claims
from .printed import PAPER, PRINTED_COR1, PRINTED_COR2
from .registry import Claim, main_for, main_with_figures, numeric_claim, run, symbolic_claim

__all__ = ["theorem1_claims", "corollary1_claims", "corollary2_claims", "all_claims", "simulation_claims",
           "table1_claims", "fig5a_claims", "fig5b_claims", "run", "main_for", "main_with_figures"]


def theorem1_claims() -> list[Claim]:
    """Theorem 1's symbolic claims: M, C_q, C_l, eps_q, eps_l against our derivation.

    Returns
    -------
    list of Claim
        One symbolic claim each, compared by ``sympy.simplify``.
    """
    sigma, k = sp.symbols("sigma k", positive=True)
    q = derive_estimator(Pattern("-u**2/(2*sigma**2)", {"sigma": None}))
    lin = derive_estimator(Pattern("k*u", {"k": None}))
    C_q = -NU * NV * FX**2 / (CS * ZS**2 * sigma**2)
    C_l = -NU * NV * FX * k / (CS * ZS)
    eps_q = (VMAX**2 / 2 + ZS * NU * AMAX / (2 * FX)) * DT
    eps_l = AMAX * DT / 2
    return [
        symbolic_claim("thm1.M_quadratic", "M = C_q x xdot for f = -u^2/(2 sigma^2)", C_q * X * XDOT, q.M),
        symbolic_claim("thm1.C_q", "C_q = -Nu Nv fx^2 / (C Z^2 sigma^2)", C_q, q.constant),
        symbolic_claim("thm1.M_linear", "M = C_l xdot for f = k u", C_l * XDOT, lin.M),
        symbolic_claim("thm1.C_l", "C_l = -Nu Nv fx k / (C Z)", C_l, lin.constant),
        symbolic_claim("thm1.eps_q", "eps_q = (v_max^2/2 + Z Nu a_max/(2 fx)) dt", eps_q, q.eps_paper),
        symbolic_claim("thm1.eps_l", "eps_l = a_max dt / 2", eps_l, lin.eps_paper),
    ]


def corollary1_claims() -> list[Claim]:
    """Corollary 1's printed numbers (delta, eta_dagger, mu, alpha, kappa) against ours.

    Returns
    -------
    list of Claim
        Numeric claims at the printing's own accuracy, plus delta <= delta_dagger.
    """
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    out = [
        numeric_claim("cor1.delta", "delta = K a^2", PRINTED_COR1["delta"], c.delta),
        numeric_claim("cor1.eta_dagger", "eta_dagger", PRINTED_COR1["eta_dagger"], c.eta_dagger),
        numeric_claim("cor1.mu", "mu = int_0^T lambda_min(Q(t)) dt", PRINTED_COR1["mu"], c.mu),
        numeric_claim("cor1.alpha", "alpha = mu / (T lambda_max(P))", PRINTED_COR1["alpha"], c.alpha),
        numeric_claim("cor1.kappa", "kappa", PRINTED_COR1["kappa"], c.kappa),
    ]
    # delta_dagger is not printed as a number; the claim is 0 < delta <= delta_dagger.
    out.append(
        Claim(
            "cor1.delta_dagger", "0 < delta <= delta_dagger (Corollary 1 applies)",
            "delta <= delta_dagger", c.delta_dagger, 0.0, 0.0,
            "match" if 0 < c.delta <= c.delta_dagger else "mismatch",
            f"delta_dagger = {c.delta_dagger:.6f} (not printed); delta = {c.delta:.4f}",
        )
    )
    return out


def _explain_cor2(printed: float, reproduced: float) -> str | None:
    """Explain a Corollary 2 difference by rounding of the Remark's printed inputs."""
    if abs(reproduced - printed) / printed > 0.01:
        return None
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    g = c.kappa * PAPER["K"] / c.alpha
    p = PRINTED_COR2
    # eps_q that would reproduce the printed bound with the other inputs fixed
    eps_q_needed = (printed / g - p["h_max"] * p["eps_l"]) / (p["v_max"] + p["eps_l"])
    return (
        f"the printed inputs (h_max={p['h_max']}, v_max={p['v_max']}, eps_q={p['eps_q']}, "
        f"eps_l={p['eps_l']}, with kappa={c.kappa:.6f}, alpha={c.alpha:.6f}) give "
        f"{reproduced:.5f}, not {printed}; eps_q = {eps_q_needed:.5f} (printed rounded to "
        f"{p['eps_q']}) would give it, so the Remark most likely used unrounded inputs"
    )


def corollary2_claims() -> list[Claim]:
    """The Remark's ISS bound of Corollary 2 from its printed inputs.

    Returns
    -------
    list of Claim
        One numeric claim; ``differs`` with the rounding explained where it applies.
    """
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    p = PRINTED_COR2
    env = IssEnvelope(h_max=p["h_max"], v_max=p["v_max"], eps_q=p["eps_q"], eps_l=p["eps_l"])
    b = corollary2(c.kappa, c.alpha, PAPER["K"], env)
    return [
        numeric_claim(
            "cor2.iss_bound", "limsup ||xi|| <= (kappa K/alpha)(h eps_l + v eps_q + eps_q eps_l)",
            p["bound"], b.value, explain=_explain_cor2,
        )
    ]


def all_claims() -> list[Claim]:
    """Every analytic claim of the paper (no simulation).

    Returns
    -------
    list of Claim
        Theorem 1, Corollary 1 and Corollary 2 claims.
    """
    return theorem1_claims() + corollary1_claims() + corollary2_claims()

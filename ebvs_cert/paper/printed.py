"""The paper's printed numbers: the references our computations are compared against.

Nothing in the library computes with these, except where a claim reproduces a printed
computation from its printed inputs (the Remark after Corollary 2); they are the
"printed" column of every claim.
"""

from __future__ import annotations

import math

__all__ = ["PAPER", "PRINTED_COR1", "PRINTED_COR2", "TABLE1", "TABLE1_GRID", "FIG5A", "FIG5B"]

#: The paper's setup as printed (Sec. V and the Remark after Corollary 2).
PAPER = {"a": 0.18, "omega": 2 * math.pi / 1.5, "K": 1.5, "p1": 2.530}
PRINTED_COR1 = {
    "delta": 0.0486,
    "eta_dagger": 0.401224,
    "mu": 0.104936,
    "alpha": 0.116941,
    "kappa": 2.638806,
}
PRINTED_COR2 = {"h_max": 0.0813, "v_max": 0.4567, "eps_q": 0.0454, "eps_l": 0.14, "bound": 1.3029}

#: Table 1 as printed: trial, sigma [px], k [1/px], v_max [m/s], a_max [m/s^2] (approximate),
#: ||e_q|| [m^2/s] and ||e_l|| [m/s] in the paper's norm (1/N_s) ||e||_2 (N_s not printed).
TABLE1 = tuple(
    dict(zip(("trial", "sigma", "k", "v_max", "a_max", "e_q", "e_l"), row))
    for row in (
        (1, 330.0, 1.299e-3, 0.45, 2.0, 0.000807, 0.004303),
        (2, 330.0, 1.299e-3, 0.65, 3.0, 0.001573, 0.006937),
        (3, 330.0, 2.205e-3, 0.45, 2.0, 0.000649, 0.003578),
        (4, 330.0, 2.205e-3, 0.65, 3.0, 0.001657, 0.007203),
        (5, 430.0, 1.299e-3, 0.45, 2.0, 0.000994, 0.004303),
        (6, 430.0, 1.299e-3, 0.65, 3.0, 0.001491, 0.006356),
        (7, 430.0, 2.205e-3, 0.45, 2.0, 0.000985, 0.004740),
        (8, 430.0, 2.205e-3, 0.65, 3.0, 0.001532, 0.007376),
    )
)
TABLE1_GRID = {"v_max": (0.45, 0.65), "sigma": (330.0, 430.0), "k": (1.299e-3, 2.205e-3)}
FIG5A = {"a": 0.18, "period": 1.5, "amplitude_tol": 0.10, "period_tol": 0.02}
FIG5B = {"offset": 0.085}

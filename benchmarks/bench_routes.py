"""Benchmark: the three certificate routes side by side on the battery of tests/certify/battery.py.

Per system (the battery, then the two HARD systems the ODE route does not certify at 0.95): the
exact (Floquet) rate, then for the SDP route (degree 4 trigonometric P(t), the Floquet-anchored
rate search), the Lyapunov-ODE route (periodic solution, proved for every t) and the lifted route
(validated transition matrices, a periodic Lyapunov sequence) the certified rate as a fraction of
the exact rate, kappa, and the wall time; the ratio columns are SDP time / ODE time and ODE time /
lifted time.

    python benchmarks/bench_routes.py
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "certify"))

from battery import HARD, battery, random_trig  # noqa: E402

from ebvs_cert.certify.lifted import certify_lifted  # noqa: E402
from ebvs_cert.certify.ltv import floquet  # noqa: E402
from ebvs_cert.certify.lyapunov import max_certified_rate  # noqa: E402
from ebvs_cert.certify.lyapunov_ode import certify_lyapunov_ode  # noqa: E402

SDP_DEGREE = 4
#: Larger systems skip the SDP route here (its degree-4 SDP takes minutes at 6-8 states).
SDP_MAX_STATES = 4


def _frac(rate: float | None, exact: float) -> str:
    return "-" if rate is None or not math.isfinite(rate) else f"{rate / exact:.4f}"


def main() -> None:
    print(f"{'system':36s} {'n':>2s} {'exact':>9s} | {'SDP frac':>8s} {'kappa':>9s} {'s':>6s} | "
          f"{'ODE frac':>8s} {'kappa':>9s} {'s':>6s} | {'lifted':>8s} {'kappa':>9s} {'s':>6s} | "
          f"{'SDP/ODE':>7s} {'ODE/lift':>8s}")
    systems = battery()
    systems.update({f"{name} (HARD)": random_trig(n, seed) for name, (n, seed) in HARD.items()})
    for name, (sys_, _) in systems.items():
        fl = floquet(sys_)
        t0 = time.perf_counter()
        rs = max_certified_rate(sys_, degree=SDP_DEGREE, fl=fl) if sys_.n <= SDP_MAX_STATES else None
        t_sdp = time.perf_counter() - t0
        t0 = time.perf_counter()
        ode = certify_lyapunov_ode(sys_, floquet_result=fl)
        t_ode = time.perf_counter() - t0
        t0 = time.perf_counter()
        lift = certify_lifted(sys_, floquet_result=fl)
        t_lift = time.perf_counter() - t0
        sdp_rate = rs.rate if rs is not None and rs.certified else None
        sdp_kappa = rs.best.kappa if rs is not None and rs.certified and rs.best is not None else None
        print(f"{name:36s} {sys_.n:2d} {fl.rate:9.5f} | {_frac(sdp_rate, fl.rate):>8s} "
              f"{'-' if sdp_kappa is None else f'{sdp_kappa:9.4g}':>9s} {t_sdp if rs is not None else math.nan:6.2f} | "
              f"{_frac(ode.alpha if ode.certified else None, fl.rate):>8s} "
              f"{'-' if ode.kappa is None else f'{ode.kappa:9.4g}':>9s} {t_ode:6.2f} | "
              f"{_frac(lift.alpha if lift.certified else None, fl.rate):>8s} "
              f"{'-' if lift.kappa is None else f'{lift.kappa:9.4g}':>9s} {t_lift:6.2f} | "
              f"{t_sdp / t_ode if rs is not None else math.nan:7.1f} {t_ode / t_lift:8.1f}",
              flush=True)


if __name__ == "__main__":
    main()

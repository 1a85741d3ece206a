"""Paper check: the open-loop estimator study (Table 1) in simulation, trial by trial.

Prints the printed Table 1 beside ours (both norms, with the spread over camera seeds and
motion repetitions), the v_max ratios and the sigma / k effects; exits non-zero on a
mismatch. Options: --seeds N, --repeats N, --duration S (each run), --motion protocol|oscillation,
--out DIR (accepted; Table 1 draws no figure), --json.
"""

import functools
import sys
from pathlib import Path

from ebvs_cert.paper.claims import main_with_figures, table1_claims
from ebvs_cert.paper.table1 import TABLE1_REPEATS, TABLE1_SECONDS, TABLE1_SEEDS


def _opt(name, kind, default):
    args = sys.argv[1:]
    return kind(args[args.index(name) + 1]) if name in args else default


if __name__ == "__main__":
    main_with_figures(functools.partial(table1_claims, duration=_opt("--duration", float, TABLE1_SECONDS),
                                        seeds=_opt("--seeds", int, TABLE1_SEEDS),
                                        repeats=_opt("--repeats", int, TABLE1_REPEATS),
                                        motion=_opt("--motion", str, "protocol")),
                      Path(__file__).parent / "out")

"""Paper check: closed loop with a fixed target (Fig. 5A) in simulation.

Prints our numbers beside the paper's claim; writes figures to paper_checks/out/ (or the
directory given with --out DIR); exits non-zero on a mismatch. Add --json for JSON.
"""

from pathlib import Path

from ebvs_cert.paper.claims import fig5a_claims, main_with_figures

if __name__ == "__main__":
    main_with_figures(fig5a_claims, Path(__file__).parent / "out")

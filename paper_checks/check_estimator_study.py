"""Paper check: the open-loop estimator study (Table 1) in simulation.

Prints our numbers beside the paper's claim; writes figures to paper_checks/out/ (or the
directory given with --out DIR); exits non-zero on a mismatch. Add --json for JSON.
"""

from pathlib import Path

from ebvs_cert.paper.claims import main_with_figures, table1_claims

if __name__ == "__main__":
    main_with_figures(table1_claims, Path(__file__).parent / "out")

"""Paper check: closed loop with a fixed target (Fig. 5A) in simulation.

Prints our numbers beside the paper's claim; writes the figures, in the paper's plot form
(*_paper*.png: position and velocity with a dashed, phase portrait with start and end
markers) and as diagnostics, to paper_checks/out/ (or the directory given with --out DIR); exits non-zero on a mismatch. Add --json for JSON.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from ebvs_cert.paper.claims import fig5a_claims, main_with_figures

if __name__ == "__main__":
    main_with_figures(fig5a_claims, Path(__file__).parent / "out")

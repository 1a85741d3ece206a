"""Paper check: Corollary 1 (constant P: delta, eta_dagger, delta_dagger, mu, alpha, kappa).

Prints each claim, the printed value, ours and the relative difference; exits
non-zero on a mismatch beyond the stated tolerance. Add --json for JSON.
"""

from ebvs_cert.paper.claims import corollary1_claims, main_for

if __name__ == "__main__":
    main_for(corollary1_claims)

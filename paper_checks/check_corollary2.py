"""Paper check: Corollary 2 (the Remark's ISS bound 1.3029).

Prints each claim, the printed value, ours and the relative difference; exits
non-zero on a mismatch beyond the stated tolerance. Add --json for JSON.
"""

from ebvs_cert.paper.claims import corollary2_claims, main_for

if __name__ == "__main__":
    main_for(corollary2_claims)

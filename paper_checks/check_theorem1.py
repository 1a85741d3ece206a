"""Paper check: Theorem 1 (estimators M and the eps forms of both examples).

Prints each claim, the printed value, ours and the relative difference; exits
non-zero on a mismatch beyond the stated tolerance. Add --json for JSON.
"""

from ebvs_cert.paper.claims import main_for, theorem1_claims

if __name__ == "__main__":
    main_for(theorem1_claims)

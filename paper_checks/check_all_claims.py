"""Paper check: every claim of the paper.

Prints each claim, the printed value, ours and the relative difference; exits
non-zero on a mismatch beyond the stated tolerance. Add --json for JSON.
"""

from ebvs_cert.paper.claims import all_claims, main_for

if __name__ == "__main__":
    main_for(all_claims)

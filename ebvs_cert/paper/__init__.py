"""The paper's claims: its printed numbers beside what ebvs_cert computes."""

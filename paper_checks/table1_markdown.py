"""README tables for Table 1 from ``ebvs-cert paper-check --simulation --json`` (stdin or a file).

    ebvs-cert paper-check --simulation --json | python paper_checks/table1_markdown.py
"""

import json
import sys

from ebvs_cert.paper.printed import TABLE1

d = json.load(open(sys.argv[1]) if len(sys.argv) > 1 else sys.stdin)
c = {x["id"]: x for x in d["claims"]}
print("| trial | sigma | k [1e-3] | v_max | a_max | printed e_q | ours e_q (1/N_s)L2 | ours e_q RMS | printed e_l | ours e_l (1/N_s)L2 | ours e_l RMS | N_s matching RMS (q / l) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def f(x):
    return f"{x['detail']['paper_norm']['mean']:.2e} +- {x['detail']['paper_norm']['std']:.1e}"


def g(x):
    return f"{x['detail']['rms']['mean']:.5f} +- {x['detail']['rms']['std']:.5f}"


for r in TABLE1:
    n = r["trial"]
    q, l = c[f"table1.trial{n}.e_q"], c[f"table1.trial{n}.e_l"]
    print(f"| {n} | {r['sigma']:.0f} | {r['k']*1e3:.3f} | {r['v_max']} | {r['a_max']:.0f} | {r['e_q']} | {f(q)} | {g(q)} | {r['e_l']} | {f(l)} | {g(l)} | {q['detail']['N_s_matching_rms']:.1f} / {l['detail']['N_s_matching_rms']:.0f} |")
print()
print("| ratio (N_s-free) | printed | ours (mean +- sd) | Theorem 1 eps ratio | status |")
print("| --- | --- | --- | --- | --- |")
for m in ("e_q", "e_l"):
    for lo, hi in ((1, 2), (3, 4), (5, 6), (7, 8)):
        x = c[f"table1.vmax_ratio.{m}.trial{hi}_over_{lo}"]
        print(f"| {m} v_max: trial {hi} / {lo} | {x['printed']:.2f} | {x['reproduced']:.3f} +- {x['detail']['ours']['std']:.3f} | {x['detail']['eps_ratio']:.2f} | {x['status']} |")
for m in ("e_q", "e_l"):
    for e in ("vmax", "sigma", "k"):
        x = c[f"table1.{e}_effect.{m}"]
        pp = ", ".join(f"{v:.2f}" for v in x["detail"]["printed_pairs"])
        print(f"| {m} {e} effect, geometric mean of 4 pairs | {x['printed']:.3f} ({pp}) | {x['reproduced']:.3f} | count worth x{x['detail']['constant_ratio']:.2f} | {x['status']} (tol {x['tolerance']:.0%}) |")

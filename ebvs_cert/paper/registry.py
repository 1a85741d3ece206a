"""Claims: a printed value beside ours, with a status that explains itself.

A claim is ``match`` when the relative difference is within its stated tolerance,
``differs`` when it is outside but the difference is explained (the script does not
fail for it), and ``mismatch`` otherwise.

Examples
--------
>>> numeric_claim("x", "a number", 0.1169, 0.11694).status
'match'
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import sympy as sp

__all__ = ["Claim", "numeric_claim", "symbolic_claim", "qualitative_claim", "printed_tolerance",
           "format_table", "run", "main_for", "main_with_figures"]

#: Relative tolerance for a number printed to the given significant digits.
def printed_tolerance(value: float) -> float:
    """Half a unit in the last printed digit, relative: the printing's own accuracy.

    Parameters
    ----------
    value : float
        A number as printed.

    Returns
    -------
    float
        The relative tolerance.
    """
    s = repr(value).lower().split("e")[0].replace("-", "").replace(".", "").lstrip("0")
    digits = max(len(s), 1)
    return 0.5 * 10 ** (1 - digits) * 1.0000001


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: printed value, ours, relative error, tolerance, status, note."""

    id: str
    claim: str
    printed: float | str
    reproduced: float | str
    rel_error: float
    tolerance: float
    status: str
    note: str
    detail: dict | None = None
    """Extra numbers behind the claim (e.g. both norms with their spread), or None."""

    def to_dict(self) -> dict:
        """The claim as a plain dict (JSON-ready).

        Returns
        -------
        dict
        """
        return asdict(self)


def numeric_claim(
    cid: str, text: str, printed: float, reproduced: float, tol: float | None = None,
    explain: Callable[[float, float], str | None] | None = None, note: str = "", detail: dict | None = None,
) -> Claim:
    """Compare a printed number with ours.

    Parameters
    ----------
    cid : str
        The claim's id (``cor1.alpha``).
    text : str
        What the paper claims, in words.
    printed : float
        The paper's printed value.
    reproduced : float
        Ours.
    tol : float, optional
        Relative tolerance; by default half a unit in the printed value's last digit.
    explain : callable, optional
        ``explain(printed, reproduced)`` returns the reason of a difference, or None.
    note : str
        Note kept when there is no explanation.
    detail : dict, optional
        Extra numbers kept with the claim.

    Returns
    -------
    Claim
        ``match`` within the tolerance, else ``differs`` (explained) or ``mismatch``.
    """
    tol = printed_tolerance(printed) if tol is None else tol
    rel = abs(reproduced - printed) / abs(printed) if printed else abs(reproduced)
    if rel <= tol:
        status = "match"
    else:
        why = explain(printed, reproduced) if explain else None
        status, note = ("differs", why) if why else ("mismatch", note or "no explanation")
    return Claim(cid, text, printed, float(reproduced), float(rel), tol, status, note, detail)


def symbolic_claim(cid: str, text: str, printed: sp.Expr, reproduced: sp.Expr) -> Claim:
    """Compare a printed formula with our derivation by ``sympy.simplify``.

    Parameters
    ----------
    cid : str
        The claim's id.
    text : str
        What the paper claims.
    printed : sympy.Expr
        The formula as printed.
    reproduced : sympy.Expr
        Our derivation.

    Returns
    -------
    Claim
    """
    diff = sp.simplify(printed - reproduced)
    ok = diff == 0
    return Claim(
        cid, text, str(printed), str(reproduced), 0.0 if ok else 1.0, 0.0,
        "match" if ok else "mismatch", "symbolic equality by sympy.simplify",
    )


def qualitative_claim(cid: str, text: str, ok: bool, note: str, differs_note: str | None = None) -> Claim:
    """A claim that holds or does not (no printed number).

    Parameters
    ----------
    cid : str
        The claim's id.
    text : str
        What the paper claims.
    ok : bool
        Whether it holds in our computation.
    note : str
        What shows it.
    differs_note : str, optional
        The explanation when it does not hold; without one the status is ``mismatch``.

    Returns
    -------
    Claim
    """
    status = "match" if ok else ("differs" if differs_note else "mismatch")
    return Claim(cid, text, "qualitative", "holds" if ok else "does not hold", 0.0, 0.0, status,
                 note if ok else (differs_note or note))


def format_table(claims: list[Claim]) -> str:
    """The claims as a text table, with the note under each that is not a match.

    Parameters
    ----------
    claims : list of Claim
        The claims to show.

    Returns
    -------
    str
    """
    rows = [f"{'id':<20} {'printed':>24} {'reproduced':>24} {'rel_err':>9}  status"]
    for c in claims:
        pr = c.printed if isinstance(c.printed, str) else f"{c.printed:.8g}"
        rp = c.reproduced if isinstance(c.reproduced, str) else f"{c.reproduced:.8g}"
        if len(pr) > 24:
            pr = pr[:21] + "..."
        if len(rp) > 24:
            rp = rp[:21] + "..."
        rows.append(f"{c.id:<20} {pr:>24} {rp:>24} {c.rel_error:9.2e}  {c.status}")
        if c.status != "match" or len(str(c.printed)) > 24:
            rows.append(f"    {c.claim}: {c.note}")
    return "\n".join(rows)


def run(claims: list[Claim], as_json: bool = False) -> int:
    """Print the claims (a table or JSON).

    Parameters
    ----------
    claims : list of Claim
        The claims to print.
    as_json : bool
        JSON instead of a table.

    Returns
    -------
    int
        1 when any claim is a mismatch, else 0 (the exit code).
    """
    if as_json:
        print(json.dumps({"claims": [c.to_dict() for c in claims]}, indent=2))
    else:
        print(format_table(claims))
    return 1 if any(c.status == "mismatch" for c in claims) else 0


def main_for(fn: Callable[[], list[Claim]]) -> None:
    """Script entry point: print the claims of ``fn()`` and exit non-zero on a mismatch.

    Parameters
    ----------
    fn : callable
        Returns the claims; ``--json`` on the command line prints JSON.
    """
    sys.exit(run(fn(), as_json="--json" in sys.argv[1:]))


def main_with_figures(fn: Callable[..., list[Claim]], default_out: str | Path = "out") -> None:
    """Script entry point of a simulated check; figures go to ``--out DIR`` or ``default_out``.

    Parameters
    ----------
    fn : callable
        ``fn(out_dir=...)`` returns the claims.
    default_out : str or Path
        Folder for the figures when ``--out`` is not given (created if missing).
    """
    args = sys.argv[1:]
    out = Path(args[args.index("--out") + 1]) if "--out" in args else Path(default_out)
    out.mkdir(parents=True, exist_ok=True)
    sys.exit(run(fn(out_dir=str(out)), as_json="--json" in args))

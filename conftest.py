"""Test-session settings for the doctests of ``ebvs_cert`` and for ``tests/`` alike."""

from __future__ import annotations

import linecache

_checkcache = linecache.checkcache


def _tolerant_checkcache(filename: str | None = None) -> None:
    """linecache.checkcache, tolerant of an entry removed while it runs.

    Each doctest starts by resetting a debugger, which checks every entry of linecache. sympy's
    lambdify puts its generated code there and a finaliser takes it out when the function is
    collected; a collection in the middle of the check (Python 3.11 reads ``cache[name]`` for a
    list of names taken before) raised KeyError and failed an unrelated doctest at random. An
    entry gone is
    an entry checked; every other entry is still checked.
    """
    for name in list(linecache.cache) if filename is None else [filename]:
        try:
            _checkcache(name)
        except KeyError:  # removed since the list was taken: nothing left to check
            pass


linecache.checkcache = _tolerant_checkcache

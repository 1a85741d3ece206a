"""The camera's f(u) read back from the cache computes what lambdify's function does, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ebvs_cert.exceptions import ProfileError
from ebvs_cert.setup import Pattern, U
from ebvs_cert.sim import profile_code

PROFILES = [
    ("-u**2/(2*sigma**2)", {"sigma": 330.0}),
    ("k*u", {"k": 2.205e-3}),
    ("exp(-u^2/w) * sin(u/7) + Abs(u)/pi", {"w": 9000.0}),
    ("log(2 + cos(u/100)) - tanh(u/300)**3", {}),
    ("sqrt(1 + (u/500)**2) + E", {}),
]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    return tmp_path


@pytest.mark.parametrize("expr, params", PROFILES)
def test_read_back_function_equals_lambdify(cache, expr, params):
    pattern = Pattern(expr=expr, params=params)
    u = np.random.default_rng(0).uniform(-1200, 1200, 2000)
    reference = sp.lambdify(U, pattern.numeric_expr(), "numpy")(u)  # the oracle: sympy's own function
    written = profile_code.numeric_profile(pattern)  # writes the cache
    assert list((cache / "results" / "profile_code").glob("*.json"))
    read = profile_code.numeric_profile(pattern)  # reads it back
    assert np.array_equal(written(u), reference) and np.array_equal(read(u), reference)


def test_code_whose_names_numpy_resolves_otherwise_is_not_kept(cache, monkeypatch):
    pattern = Pattern(expr="erf(u/300)", params={})  # lambdify takes erf from math (scalars only)
    assert profile_code.portable_code(pattern) is None
    calls = []
    real = profile_code._lambdified
    monkeypatch.setattr(profile_code, "_lambdified", lambda p: calls.append(1) or real(p))
    for _ in range(2):
        assert profile_code.numeric_profile(pattern)(150.0) == real(pattern)(150.0)
    assert len(calls) >= 3  # lambdified on every call, never read from the cache


def test_a_sympy_profile_is_lambdified_and_a_missing_value_is_an_error(cache):
    pattern = Pattern(expr=-U**2 / 2000, params={})
    assert profile_code.numeric_profile(pattern)(np.array([20.0]))[0] == pytest.approx(-0.2)
    with pytest.raises(ProfileError, match="needs a value"):
        profile_code.numeric_profile(Pattern(expr="k*u", params={"k": None}))
    assert not list((cache / "results" / "profile_code").glob("*.json"))


def test_a_simulation_seen_before_loads_no_sympy(two_fresh_processes):
    """The second run of the default loop with events (law, Theorem 1's constants, f(u)) needs no sympy."""
    code = ("import sys\n"
            "from ebvs_cert.sim.closed_loop import SimConfig, simulate\n"
            "r = simulate(None, SimConfig(duration=0.2))\n"
            "print(repr(float(r.x[-1])), 'sympy' in sys.modules, 'casadi' in sys.modules)\n")
    runs = two_fresh_processes(code)
    assert runs[0][1:] == ["True", "True"] and runs[1][1:] == ["False", "False"]
    assert runs[0][0] == runs[1][0]  # the same run, bit for bit

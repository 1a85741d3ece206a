"""Monitor patterns: the profile must be a function of u alone, parameters positive."""

import pytest

from ebvs_cert.exceptions import ProfileError
from ebvs_cert.setup import Pattern


@pytest.mark.parametrize("expr", ["x*u", "u + t", "xdot*u**2"])
def test_profile_not_function_of_u(expr):
    with pytest.raises(ProfileError, match="function of u alone"):
        Pattern(expr, {})


def test_profile_constant_rejected():
    with pytest.raises(ProfileError, match="does not depend on u"):
        Pattern("3", {})


def test_profile_unparsable():
    with pytest.raises(ProfileError, match="cannot parse"):
        Pattern("u**", {})


@pytest.mark.parametrize("value", [-5.0, 0.0, -1])
def test_parameter_must_be_positive(value):
    """Parameters are positive sympy symbols: a sign belongs in the expression."""
    with pytest.raises(ProfileError, match="positive"):
        Pattern("-u**2/(2*sigma**2)", {"sigma": value})


def test_unvalued_parameter_stays_symbolic():
    p = Pattern("k*u", {"k": None})
    assert set(p.symbols()) == {"k"} and p.param_dict == {"k": None}

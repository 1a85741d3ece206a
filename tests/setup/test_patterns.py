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


def test_text_is_checked_without_sympy_and_parsed_on_first_use():
    """A text profile keeps its text; ``symbolic`` is sympy's reading of it (``^`` as ``**``)."""
    p = Pattern("-u^2/(2*sigma^2)", {"sigma": 330.0})
    assert p.expr == "-u^2/(2*sigma^2)"
    assert p.symbolic == Pattern("-u**2/(2*sigma**2)", {"sigma": 330.0}).symbolic
    assert p.symbolic is p.symbolic  # parsed once


def test_what_only_sympy_can_tell_is_raised_on_first_symbolic_use():
    p = Pattern("u - u", {})  # depends on u in the text, not once simplified
    with pytest.raises(ProfileError, match="does not depend on u"):
        _ = p.symbolic


def test_sympy_expression_is_checked_at_construction():
    sp = pytest.importorskip("sympy")
    x, u = sp.symbols("x u")
    with pytest.raises(ProfileError, match="function of u alone"):
        Pattern(x * u, {})
    assert Pattern(2 * u, {}).symbolic == 2 * sp.Symbol("u", real=True)


def test_the_loop_models_never_import_sympy():
    """The default certify path (setup, sampled loop, its certificate) loads no sympy."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from ebvs_cert.setup import paper_setup\n"
            "from ebvs_cert.certify.loop_models import certify_sampled_loop\n"
            "from ebvs_cert.cli import loops\n"
            "c = certify_sampled_loop(paper_setup(), phases=1, refine=False)\n"
            "print(c.certified, 'sympy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True False"

"""The lazy facade: names load on first use, once, and unknown names raise AttributeError."""

from __future__ import annotations

import subprocess
import sys

import pytest

import ebvs_cert
import ebvs_cert.certify
import ebvs_cert.model


@pytest.mark.parametrize("package", [ebvs_cert, ebvs_cert.certify, ebvs_cert.model])
def test_every_listed_name_resolves_and_is_cached(package):
    for name in package._LAZY:
        value = getattr(package, name)
        assert vars(package)[name] is value
        assert name in dir(package)


@pytest.mark.parametrize("package", [ebvs_cert, ebvs_cert.certify, ebvs_cert.model])
def test_unknown_name_raises_attribute_error(package):
    with pytest.raises(AttributeError, match="no_such_name"):
        package.no_such_name  # noqa: B018


def test_import_of_the_facade_loads_no_heavy_stack():
    code = "import sys, ebvs_cert; print(sorted(m for m in ('sympy', 'cvxpy', 'numba', 'casadi') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"

"""Our C builds: keyed by what they depend on, the portable fallback, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from ebvs_cert import ckernels
from ebvs_cert.exceptions import CodegenError

SRC = Path(ckernels.__file__).parent / "sim" / "kernels.c"


def test_the_build_key_holds_the_source_flags_and_tag(tmp_path, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    a = ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so", tag="cpu A")
    assert a == ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so", tag="cpu A")  # cached
    assert a != ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so", tag="cpu B")
    assert a != ckernels.compile_c(SRC, ("-O1", *ckernels.PORTABLE_FLAGS[1:]), ".so", tag="cpu A")
    copy = tmp_path / "kernels.c"
    copy.write_text(SRC.read_text() + "\n/* changed */\n")
    assert a != ckernels.compile_c(copy, ckernels.PORTABLE_FLAGS, ".so", tag="cpu A")


def test_a_compiler_refusing_the_native_flags_gets_the_portable_build(tmp_path, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    monkeypatch.setattr(ckernels, "NATIVE_FLAGS", ("-O2", "--no-such-flag-of-any-compiler", "-shared", "-fPIC"))
    got = ckernels.build_kernels(SRC)
    assert got == ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so")
    calls = []
    real = ckernels.subprocess.run
    monkeypatch.setattr(ckernels.subprocess, "run", lambda *a, **k: calls.append(a) or real(*a, **k))
    assert ckernels.build_kernels(SRC) == got and not calls  # the refusal is remembered: no compiler run


def test_no_compiler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(ckernels.shutil, "which", lambda name: None)
    with pytest.raises(CodegenError, match="no C compiler found"):
        ckernels.build_kernels(SRC)


def test_address_refuses_what_c_must_not_see():
    import numpy as np

    a = np.zeros((3, 4))
    assert ckernels.address(a, "a", np.float64, 12, writable=True, shape=(3, 4)) == a.ctypes.data
    with pytest.raises(TypeError, match="float64"):
        ckernels.address([0.0], "a", np.float64)
    with pytest.raises(ValueError, match="C-contiguous"):
        ckernels.address(a.T, "a", np.float64)
    with pytest.raises(ValueError, match="shape"):
        ckernels.address(a, "a", np.float64, shape=(4, 3))

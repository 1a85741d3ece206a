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
    monkeypatch.setattr(ckernels, "NATIVE_FLAGS", ("-O2", "-march=no-such-cpu", "-shared", "-fPIC"))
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


def test_threads_building_at_once_all_get_the_build(tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda _: ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so", tag="threads"),
                            range(4)))
    assert len(set(got)) == 1 and got[0].exists()
    assert not list(tmp_path.glob("*.tmp"))  # no build left half-way


def test_an_unwritable_cache_folder_builds_in_a_folder_of_the_process(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("EBVS_CERT_CACHE", str(blocker / "cache"))  # cannot be made: under a file
    d = ckernels.build_dir()
    assert d.is_dir() and not str(d).startswith(str(blocker))
    assert ckernels.build_kernels(SRC, native=False).parent == d


def test_a_native_build_that_failed_otherwise_is_tried_again(tmp_path, monkeypatch):
    """A compiler that stopped without naming the flag (killed, out of disk) leaves no mark."""
    import shutil as sh
    import stat

    wrapper = tmp_path / "cc-once"
    wrapper.write_text(f'#!/bin/sh\ncase "$*" in *march=native*) exit 3;; esac\nexec {sh.which("cc") or sh.which("gcc")} "$@"\n')
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(wrapper))
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path / "cache"))
    assert ckernels.build_kernels(SRC) == ckernels.compile_c(SRC, ckernels.PORTABLE_FLAGS, ".so")
    assert not list((tmp_path / "cache").glob("*.refused"))


def test_builds_are_readable_as_the_umask_allows(tmp_path, monkeypatch):
    """A build gets the compiler's own file mode (a cache shared by users loads for each of them)."""
    import os

    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    old = os.umask(0o022)
    os.umask(old)
    mode = ckernels.build_kernels(SRC, native=False).stat().st_mode & 0o777
    assert mode & 0o444 == 0o444 & ~old

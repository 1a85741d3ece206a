"""Generated C against the numpy law and the casadi Function (independent evaluation routes)."""

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from ebvs_cert import ckernels, codegen
from ebvs_cert.codegen import CodegenError, compile_shared, generate, load
from ebvs_cert.model.control_law import casadi_law, law_parameters, numpy_law

C_TOL = 1e-9          # generated C program (text I/O with %.17g) against numpy
EXACT_TOL = 1e-12     # same arithmetic in memory


@pytest.fixture(scope="module")
def inputs():
    rng = np.random.default_rng(42)
    n = 300
    return (rng.uniform(0, 30, n), rng.uniform(-0.15, 0.15, n), rng.uniform(-1.0, 1.0, n))


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def test_casadi_function_matches_numpy(paper, inputs):
    F = casadi_law(paper)
    assert F.name() == "ebvs_control" and F.name_in() == ["t", "xv_hat", "v_hat"]
    u_np = numpy_law(paper)(*inputs)
    u_ca = np.array(F(*[ca.DM(x).T for x in inputs])).ravel()
    np.testing.assert_allclose(u_ca, u_np, rtol=EXACT_TOL, atol=EXACT_TOL)
    Fp = casadi_law(parametric=True)
    p = ca.DM(list(law_parameters(paper).values()))
    u_p = np.array([float(Fp(t, a, b, p)) for t, a, b in zip(*(x[:40] for x in inputs))])
    np.testing.assert_allclose(u_p, u_np[:40], rtol=EXACT_TOL, atol=EXACT_TOL)


def test_switching_uses_v_hat(paper):
    paper = paper.replace(control={"switch": "v_hat"})
    u = numpy_law(paper)
    # with v_hat > 0 the forward p2, p3 apply; with v_hat < 0 the backward ones
    t = 0.3
    pf, pb = paper.plant, paper.plant
    w, a = paper.orbit.omega, paper.orbit.a
    ff = lambda p1, p2, p3: (p1 * a * w * np.cos(w * t) - a * w * w * np.sin(w * t) + p3  # noqa: E731
                             - paper.control.K * (0.0 - a**3 * w**2 * np.sin(w * t) * np.cos(w * t) ** 2)) / p2
    assert u(t, 0.0, 0.5) == pytest.approx(ff(pf.p1_fwd, pf.p2_fwd, pf.p3_fwd), rel=1e-12)
    assert u(t, 0.0, -0.5) == pytest.approx(ff(pb.p1_bwd, pb.p2_bwd, pb.p3_bwd), rel=1e-12)


def test_reference_switch_uses_the_orbit_velocity(paper, inputs):
    """switch = "reference": the constants follow sign(cos(omega t)), whatever v_hat is; the
    generated C agrees with numpy; an unknown switch is refused."""
    import dataclasses

    from ebvs_cert.exceptions import ConfigError

    ref = dataclasses.replace(paper, control=dataclasses.replace(paper.control, switch="reference"))
    u = numpy_law(ref)
    w, a, K, pl = paper.orbit.omega, paper.orbit.a, paper.control.K, paper.plant

    def law8(t, xv, v, p1, p2, p3):
        return (p1 * a * w * np.cos(w * t) - a * w * w * np.sin(w * t) + p3
                - K * (xv * v - a**3 * w**2 * np.sin(w * t) * np.cos(w * t) ** 2)) / p2

    t_fwd, t_bwd = 0.1, np.pi / w  # cos(w t) > 0, < 0
    for v in (-0.3, 0.3):  # the sign of v_hat no longer matters
        assert u(t_fwd, 0.01, v) == pytest.approx(law8(t_fwd, 0.01, v, pl.p1_fwd, pl.p2_fwd, pl.p3_fwd), rel=1e-9)
        assert u(t_bwd, 0.01, v) == pytest.approx(law8(t_bwd, 0.01, v, pl.p1_bwd, pl.p2_bwd, pl.p3_bwd), rel=1e-9)
    np.testing.assert_allclose(load(ref).batch(*inputs), u(*inputs), rtol=EXACT_TOL, atol=EXACT_TOL)
    vhat = dataclasses.replace(paper, control=dataclasses.replace(paper.control, switch="v_hat"))
    assert load(ref).path != load(vhat).path  # a different controller, a different build
    with pytest.raises(ConfigError, match="switch"):
        dataclasses.replace(paper.control, switch="sign")

def test_shared_library_matches_numpy(paper, inputs):
    law = load(paper)
    np.testing.assert_allclose(law.batch(*inputs), numpy_law(paper)(*inputs), rtol=EXACT_TOL, atol=EXACT_TOL)
    assert law(*(x[0] for x in inputs)) == pytest.approx(float(numpy_law(paper)(*(x[0] for x in inputs))),
                                                          abs=EXACT_TOL)
    lp = load(paper, parametric=True)
    np.testing.assert_allclose(lp.batch(*inputs), law.batch(*inputs), rtol=EXACT_TOL, atol=EXACT_TOL)


def test_casadi_external_loads_generated_code(paper, inputs, tmp_path):
    gen = generate(tmp_path, paper)
    ext = ca.external("ebvs_control", str(compile_shared(gen)))
    F = casadi_law(paper)
    for t, a, b in zip(*(x[:20] for x in inputs)):
        assert float(ext(t, a, b)) == pytest.approx(float(F(t, a, b)), abs=EXACT_TOL)


def test_standalone_program_plain_cc_line(paper, inputs, tmp_path):
    """Exactly the README's build line, in the output directory."""
    gen = generate(tmp_path, paper)
    assert gen.c_file.name == "ebvs_control.c" and gen.h_file.exists()
    proc = subprocess.run(["cc", "-O2", "ebvs_control.c", "-lm", "-o", "ebvs_control"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    text = "\n".join(f"{float(t)!r} {float(a)!r} {float(b)!r}" for t, a, b in zip(*inputs))
    run = subprocess.run([str(tmp_path / "ebvs_control")], input=text, capture_output=True, text=True)
    assert run.returncode == 0
    u_c = np.array([float(x) for x in run.stdout.split()])
    assert len(u_c) == len(inputs[0])
    np.testing.assert_allclose(u_c, numpy_law(paper)(*inputs), rtol=C_TOL, atol=C_TOL)
    F = casadi_law(paper)
    np.testing.assert_allclose(u_c[:20], [float(F(*(x[i] for x in inputs))) for i in range(20)],
                               rtol=C_TOL, atol=C_TOL)


def test_build_cache_by_content(paper, tmp_path, monkeypatch):
    gen = generate(tmp_path / "a", paper)
    so1 = compile_shared(gen)

    def no_compiler(*a, **k):
        raise AssertionError("compiler must not run for a cached build")

    monkeypatch.setattr(ckernels.subprocess, "run", no_compiler)
    gen2 = generate(tmp_path / "b", paper)  # same content, other file name and place
    assert compile_shared(gen2) == so1
    import dataclasses

    other = dataclasses.replace(paper, control=dataclasses.replace(paper.control, K=2.0))
    gen3 = generate(tmp_path / "c", other)
    with pytest.raises(AssertionError):
        compile_shared(gen3)  # new content: a new build is needed


def test_compiler_error_reported(tmp_path, paper):
    gen = generate(tmp_path, paper)
    gen.c_file.write_text(gen.c_file.read_text() + "\nthis is not C;\n")
    with pytest.raises(CodegenError, match="C compiler failed \\(exit"):
        compile_shared(gen)


def test_no_compiler_clear_error(monkeypatch, tmp_path, paper):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(ckernels.shutil, "which", lambda name: None)
    gen = generate(tmp_path, paper)
    with pytest.raises(CodegenError, match="no C compiler found"):
        compile_shared(gen)


def test_codegen_cli(tmp_path, capsys):
    import json

    from ebvs_cert.cli.main import main

    assert main(["codegen", "--out", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["function"] == "ebvs_control" and d["inputs"] == ["t", "xv_hat", "v_hat"]
    assert d["parameters"]["K"] == 1.5 and (tmp_path / "ebvs_control.c").exists()
    assert shutil.which("cc")


def test_load_remembers_the_build_of_a_law(paper, inputs, tmp_path, monkeypatch):
    """load() of a law it loaded before runs neither generator nor compiler, and gives the same law."""
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path / "fresh"))
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    first = load(paper)
    calls = []
    real = codegen._build_law
    monkeypatch.setattr(codegen, "_build_law", lambda *a: calls.append(a) or real(*a))
    again = load(paper)
    assert again.path == first.path and not calls
    np.testing.assert_array_equal(again.batch(*inputs), numpy_law(paper)(*inputs))
    import dataclasses

    other = dataclasses.replace(paper, control=dataclasses.replace(paper.control, switch="v_hat"))
    assert load(other).path != first.path and len(calls) == 1  # the switch is part of the law
    first.path.unlink()  # a build removed from the cache is built again
    assert load(paper).path == first.path and first.path.exists() and len(calls) == 2


def test_a_moved_cache_folder_keeps_its_laws(paper, tmp_path, monkeypatch):
    """The cache remembers a build by its file name, found in the cache folder of now."""
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path / "before"))
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    first = load(paper)
    shutil.copytree(tmp_path / "before", tmp_path / "after")
    shutil.rmtree(tmp_path / "before")
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path / "after"))
    calls = []
    real = codegen._build_law
    monkeypatch.setattr(codegen, "_build_law", lambda *a: calls.append(a) or real(*a))
    moved = load(paper)
    assert moved.path == tmp_path / "after" / first.path.name and not calls


def test_a_law_loaded_before_loads_neither_sympy_nor_casadi(two_fresh_processes):
    code = ("import sys\n"
            "from ebvs_cert.codegen import load\n"
            "u = load()(0.3, 0.01, 0.2)\n"
            "print(repr(u), 'sympy' in sys.modules, 'casadi' in sys.modules)\n")
    runs = two_fresh_processes(code)
    assert runs[0][1:] == ["True", "True"] and runs[1][1:] == ["False", "False"]
    assert runs[0][0] == runs[1][0]


def test_a_damaged_cached_law_is_built_again(tmp_path):
    """A cached build that no longer loads (truncated, overwritten) is rebuilt once, not fatal: one
    process builds, the build is damaged, a second process loads the same law."""
    import os
    import sys

    env = {**os.environ, "EBVS_CERT_CACHE": str(tmp_path)}
    code = ("from ebvs_cert.codegen import load\n"
            "law = load()\n"
            "print(law.path, law(0.1, 0.01, 0.2).hex())")
    run = lambda: subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,  # noqa: E731
                                 env=env).stdout.split()
    path, u = run()
    with open(path, "wb") as fh:  # no process has it loaded now
        fh.write(b"not a shared library")
    path2, u2 = run()
    assert (path2, u2) == (path, u)

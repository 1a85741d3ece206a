"""The parser, ``--version``, help texts, exit codes and the no-traceback guarantee."""

import argparse
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import ebvs_cert
from ebvs_cert.cli.main import EXIT_INTERNAL, EXIT_USAGE, build_parser, main
from ebvs_cert.setup import Control

#: The module (``ebvs_cert.cli.main`` the attribute is the function of that name).
cli_main = importlib.import_module("ebvs_cert.cli.main")

ROOT = Path(__file__).resolve().parents[2]
EXE = ROOT / ".venv" / "bin" / "ebvs-cert"
#: Seconds a refused command may take through a subprocess (imports included).
SUBPROCESS_TIMEOUT = 120


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield name, sub
                for sub_name, subsub in _subparsers(sub):
                    yield f"{name} {sub_name}", subsub


def _all_parsers():
    p = build_parser()
    return [("", p), *_subparsers(p)]


@pytest.mark.parametrize("name,parser", _all_parsers(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_option_has_help(name, parser):
    missing = [a.dest for a in parser._actions
               if not isinstance(a, argparse._SubParsersAction) and not (a.help and a.help.strip())]
    assert not missing, f"'ebvs-cert {name}': options without help: {missing}"


def test_every_command_has_help():
    for action in build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {c.dest: c.help for c in action._choices_actions}
            assert all(helps.values()), helps


@pytest.mark.parametrize("name", [n for n, _ in _all_parsers()])
def test_help_exits_0(name, capsys):
    assert main([*name.split(), "--help"]) == 0
    assert "usage: ebvs-cert" in capsys.readouterr().out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ebvs-cert {ebvs_cert.__version__}"


def test_every_handler_exists():
    for name, parser in _all_parsers():
        handler = parser.get_default("handler")
        if handler is not None:
            module, func = handler
            assert callable(getattr(importlib.import_module(f"ebvs_cert.cli.{module}"), func)), name


@pytest.mark.parametrize("argv,fragment", [
    ([], "required: COMMAND"),
    (["bogus"], "invalid choice: 'bogus'"),
    (["certify", "--degree", "four"], "expected a whole number"),
    (["certify", "--nope"], "unrecognized arguments: --nope"),
    (["events"], "required: SUBCOMMAND"),
])
def test_usage_errors_one_line_exit_2(capsys, argv, fragment):
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("ebvs-cert: error: ") and fragment in err, err


def test_bad_config_file(tmp_path, capsys):
    f = tmp_path / "x.toml"
    f.write_text("[orbit\n")
    assert main(["certify", "--config", str(f)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "not valid TOML" in err


def test_missing_config_file(tmp_path, capsys):
    assert main(["certify", "--config", str(tmp_path / "none.toml")]) == EXIT_USAGE
    assert len(capsys.readouterr().err.splitlines()) == 1


def _raise(exc):
    def handler(args):
        raise exc

    return handler


@pytest.mark.parametrize("exc,code", [
    (ValueError("bad\nvalue"), EXIT_USAGE),
    (OSError(2, "No such file or directory", "/x"), EXIT_USAGE),
    (IndexError("index 1 is out of bounds"), EXIT_USAGE),
    (RuntimeError("surprise"), EXIT_INTERNAL),
    (AssertionError(), EXIT_INTERNAL),
])
def test_top_level_catch(monkeypatch, capsys, exc, code):
    """Whatever a command raises: one line, never a traceback; a bug says how to see it."""
    monkeypatch.setattr(cli_main, "_dispatch", _raise(exc))
    monkeypatch.delenv(cli_main.DEBUG_ENV, raising=False)
    assert main(["certify"]) == code
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    if code == EXIT_INTERNAL:
        assert "EBVS_DEBUG=1" in err


def test_debug_env_shows_the_traceback(monkeypatch, capsys):
    monkeypatch.setattr(cli_main, "_dispatch", _raise(RuntimeError("surprise")))
    monkeypatch.setenv(cli_main.DEBUG_ENV, "1")
    assert main(["certify"]) == EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err


def test_broken_pipe_exits_0(monkeypatch):
    monkeypatch.setattr(cli_main, "_dispatch", _raise(BrokenPipeError()))
    monkeypatch.setattr(sys, "stderr", open("/dev/null", "w"))
    assert main(["certify"]) == 0


# ------------------------------------------------------------------ through the console script
def _run(*argv, cwd=None):
    return subprocess.run([str(EXE), *argv], capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT,
                          cwd=cwd)


needs_exe = pytest.mark.skipif(not EXE.exists(), reason="the console script is not installed in .venv")


@needs_exe
def test_version_subprocess_is_lazy():
    r = _run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"ebvs-cert {ebvs_cert.__version__}" and not r.stderr
    # the command modules (and cvxpy, numba, casadi) are not imported for --version
    code = ("import sys; from ebvs_cert.cli.main import main; main(['--version']); "
            "heavy = [m for m in ('cvxpy', 'numba', 'casadi', 'ebvs_cert.cli.certify') if m in sys.modules]; "
            "assert not heavy, heavy")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT)
    assert r.returncode == 0, r.stderr


#: Commands that crashed (issue 9). Through the console script: the first of each exit code (a
#: fresh interpreter, the real entry point); all of them in-process, with the same assertions.
CRASHED = [
    (["estimator", "--profile", "k*u", "--kernel", "40"], 2),
    (["certify-ltv", "--matrix", "[[0.1, 1], [0, 0.1]]", "--period", "pi"], 1),
    (["simulate", "--duration", "0.004"], 2),
    (["stability-map", "--n", "3", "--sdp-n", "0", "--out", "/nonexistent_dir/m.png"], 2),
    (["certify", "--model", "paper", "--degree", "100"], 2),
    (["calibrate", "--events", "/nonexistent.raw", "--truth", "/etc/hostname"], 2),
]


def _check_refusal(code, stderr):
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("ebvs-cert: error: "), stderr
    else:
        assert any(line.startswith("ebvs-cert: not certified: ") for line in lines), stderr


@needs_exe
@pytest.mark.parametrize("argv,code", CRASHED[:2])
def test_subprocess_no_traceback(tmp_path, argv, code):
    r = _run(*argv, cwd=tmp_path)
    assert r.returncode == code, r.stderr
    _check_refusal(code, r.stderr)


@pytest.mark.parametrize("argv,code", CRASHED)
def test_in_process_no_traceback(tmp_path, monkeypatch, capsys, argv, code):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == code
    _check_refusal(code, capsys.readouterr().err)


def test_law_switch_help_names_the_default_setups_switch():
    """The help of --law-switch states the default setup's [control] switch (it said v_hat while
    the default was reference)."""
    sub = dict(_all_parsers())["certify"]
    (action,) = [a for a in sub._actions if "--law-switch" in a.option_strings]
    assert f"{Control().switch} in the default setup" in action.help

"""Benchmark: the commands as a user runs them, end to end (new process, imports and first calls included).

Each command runs ROUNDS times in a fresh process; the table gives the best and median wall
time, and for the simulator the real-time factor from the wall time of the whole command
beside the in-process figure the command reports itself. Baseline: ``python -c pass``
(the interpreter's own start-up) and ``ebvs-cert --version`` (start-up of our CLI). The
first run after an install is timed once per command on empty caches (numba's, through
NUMBA_CACHE_DIR, and ours, through EBVS_CERT_CACHE): the compilation a new machine pays once.

Run: python benchmarks/bench_cli.py [--rounds N]
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ebvs_cert

ROUNDS = 3
SIM_SECONDS = 30.0


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("ebvs-cert")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ebvs-cert")
    return [found] if found else [sys.executable, "-m", "ebvs_cert.cli"]


def _time(cmd: list[str], rounds: int, env: dict[str, str] | None = None) -> tuple[list[float], str]:
    walls, out = [], ""
    for _ in range(rounds):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        walls.append(time.perf_counter() - t0)
        if p.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-300:]}")
        out = p.stdout
    return walls, out


def main(rounds: int = ROUNDS) -> None:
    cli = _cli()
    # the package's bytecode, as pip writes it at install: an editable install where
    # PYTHONDONTWRITEBYTECODE is set (it is on this machine) would compile every imported
    # module again in each command (0.5 s for the whole package)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(Path(ebvs_cert.__file__).parent)], check=True,
                   capture_output=True)
    rows = []
    base, _ = _time([sys.executable, "-c", "pass"], rounds)
    rows.append(("python -c pass (interpreter start-up)", base, ""))
    ver, _ = _time([*cli, "--version"], rounds)
    rows.append(("ebvs-cert --version", ver, ""))
    cert, out = _time([*cli, "certify", "--json"], rounds)
    d = json.loads(out)
    inproc = d.get("seconds", {}).get("total", 0.0)
    rows.append(("ebvs-cert certify --json", cert, f"model {d['model']}, ISS included; in-process {inproc:.2f} s"))
    cert, out = _time([*cli, "certify", "--model", "paper", "--json"], rounds)
    d = json.loads(out)
    inproc = sum(d.get("seconds", {}).values())
    rows.append(("ebvs-cert certify --model paper --json", cert, f"in-process steps {inproc:.2f} s"))
    us, out = _time([*cli, "certify", "--phases", "us", "--json"], 1)
    d = json.loads(out)
    rows.append(("ebvs-cert certify --phases us --json", us,
                 f"{len(d['cases'])} phases, certified {d['certified']}, rate "
                 f"{'-' if d['certified_rate'] is None else format(d['certified_rate'], '.5g')} of "
                 f"exact {d['floquet_rate']:.5g}/s; once"))
    sim, out = _time([*cli, "simulate", "--duration", str(SIM_SECONDS), "--json"], rounds)
    d = json.loads(out)
    rt = d.get("realtime_factor") or d.get("metrics", {}).get("realtime_factor")
    rows.append((f"ebvs-cert simulate --duration {SIM_SECONDS:.0f} --json", sim,
                 f"real time x{SIM_SECONDS / min(sim):.1f} end to end, x{rt:.1f} in-process" if rt else
                 f"real time x{SIM_SECONDS / min(sim):.1f} end to end"))
    for name, cmd in (("certify --json", ["certify", "--json"]),
                      (f"simulate --duration {SIM_SECONDS:.0f} --json", ["simulate", "--duration", str(SIM_SECONDS),
                                                                         "--json"])):
        with tempfile.TemporaryDirectory() as empty:
            env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(empty, "numba"),
                   "EBVS_CERT_CACHE": os.path.join(empty, "ours")}
            first, _ = _time([*cli, *cmd], 1, env)
        rows.append((f"ebvs-cert {name}, first run", first, "empty caches: what an install pays once"))
    print(f"end-to-end commands, {rounds} fresh processes each, first runs once (2-core machine)")
    print(f"{'command':<52} {'best s':>7} {'median s':>9} {'x start-up':>11}  note")
    b = min(ver)
    for name, walls, note in rows:
        print(f"{name:<52} {min(walls):>7.2f} {statistics.median(walls):>9.2f} {min(walls) / b:>10.1f}x  {note}")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[args.index("--rounds") + 1]) if "--rounds" in args else ROUNDS)

"""CLI commands over the runtime (``run``) and the calibration (``calibrate``)."""

import json

import numpy as np
import pytest

from ebvs_cert.cli.main import main
from ebvs_cert.events import write_evt3
from ebvs_cert.setup import load_setup
from ebvs_cert.sim.dvs import DvsCamera, DvsParams
from ebvs_cert.sim.study import calibrate_alphas, random_oscillation


def test_cli_run_replay(tmp_path, recording, capsys):
    f = tmp_path / "r.raw"
    write_evt3(f, recording.events)
    assert main(["run", "--source", str(f), "--actuator", "sim", "--log", str(tmp_path / "l.csv"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["windows"] > 1000 and not d["safe_stop"] and d["latency_us_p99"] > 0


def test_calibrate_from_recording(paper, tmp_path, capsys):
    """Open-loop recording with ground truth -> constants close to the simulator's own calibration."""
    rng = np.random.default_rng(5)
    motion = random_oscillation(0.6, rng)
    cam = DvsCamera(paper, DvsParams(seed=5))
    cam.start(float(motion.x(0.0)))
    dt = paper.control.dt
    for k in range(int(8.0 / dt)):
        ts = k * dt + np.linspace(0, dt, 21)
        cam.advance(ts, motion.x(ts))
    write_evt3(tmp_path / "cal.raw", cam.events())
    tt = np.arange(0, 8.0, 1e-3)
    np.savetxt(tmp_path / "truth.csv", np.c_[tt * 1e6, motion.x(tt)], delimiter=",", header="t_us,x_m", comments="")
    assert main(["calibrate", "--events", str(tmp_path / "cal.raw"), "--truth", str(tmp_path / "truth.csv"),
                 "--out", str(tmp_path / "setup.toml"), "--error-bound", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    aq, al = calibrate_alphas(paper, DvsParams(seed=5))
    assert d["alpha_q"] == pytest.approx(aq, rel=0.1) and d["alpha_l"] == pytest.approx(al, rel=0.1)
    s = load_setup(tmp_path / "setup.toml")
    assert s.control.alpha_q == pytest.approx(d["alpha_q"])
    # the measured per-window error bound, written for certify's radii, is a real maximum
    assert s.iss.eps_q == pytest.approx(d["max_window_error_q"]) and s.iss.eps_l == pytest.approx(d["max_window_error_l"])
    assert d["max_window_error_q"] >= d["e_q"] > 0 and d["max_window_error_l"] >= d["e_l"] > 0

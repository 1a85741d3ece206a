"""Runtime: replay, watchdog stops, never a NaN, actuators, logs; sim-in-the-loop."""

import math
import socket

import numpy as np
import pytest

from ebvs_cert.events.io import EventFormatError
from ebvs_cert.runtime.actuators import (
    FLAG_SAFE_STOP,
    PACKET,
    ActuatorError,
    NullActuator,
    SimActuator,
    UdpActuator,
    open_actuator,
    pack_command,
    unpack_command,
)
from ebvs_cert.runtime.loop import (
    RuntimeConfig,
    StreamingCounter,
    plot_run_log,
    read_run_log,
    run,
    setup_kernels,
)
from ebvs_cert.sim.dvs import EVENT_DTYPE


class Recorder(NullActuator):
    def __init__(self):
        super().__init__()
        self.commands = []

    def send(self, seq, t_us, u, flags=0):
        super().send(seq, t_us, u, flags)
        self.commands.append((seq, t_us, u, flags))


@pytest.fixture(scope="module")
def recording(paper):
    from ebvs_cert.sim.closed_loop import SimConfig, simulate

    r = simulate(paper, SimConfig(duration=6.0, store_events=True))
    return r


def chunks(ev, n=20000):
    for i in range(0, len(ev), n):
        yield ev[i:i + n]


def test_replay_matches_simulated_commands(paper, recording, tmp_path):
    """The runtime on the simulator's own events, with its constants, gives its commands."""
    import dataclasses

    aq, al = recording.alphas
    setup = dataclasses.replace(paper, control=dataclasses.replace(paper.control, alpha_q=aq, alpha_l=al))
    act = Recorder()
    log = tmp_path / "run.csv"
    s = run(chunks(recording.events), act, setup, RuntimeConfig(), log_path=log)
    assert not s.stopped and s.windows >= len(recording.t) - 1
    u_rt = np.array([c[2] for c in act.commands])
    # window k's command is the simulator's command of window k + 1 (computed from windows <= k)
    n = min(len(u_rt), len(recording.u)) - 1
    assert np.corrcoef(u_rt[:n], recording.u[1:n + 1])[0, 1] > 0.99
    assert all(math.isfinite(c[2]) and abs(c[2]) <= 1.0 for c in act.commands)
    L = read_run_log(log)
    assert len(L["u"]) == s.windows and set(L["status"]) == {"ok"}
    plot_run_log(log, str(tmp_path / "run.png"))
    assert (tmp_path / "run.png").stat().st_size > 5000


def test_streaming_counter_matches_file_count(paper, recording):
    from ebvs_cert.events.counting import count_arrays_numpy

    kernels = setup_kernels(paper)
    c = StreamingCounter(kernels, 5000)
    got = [net for _, net, _ in c.feed(recording.events[:100000])]
    got += [net for _, net, _ in c.feed(recording.events[100000:])]
    got.append(c.flush()[1])
    want, _ = count_arrays_numpy(recording.events, kernels, 5000)
    np.testing.assert_array_equal(np.array(got)[: len(want)], want)


def test_watchdog_stops_when_events_stop(paper, recording):
    ev = recording.events
    cut = ev[(ev["t"] < 2_000_000) | (ev["t"] > 2_600_000)]  # 600 ms of silence
    act = Recorder()
    s = run(chunks(cut), act, paper, RuntimeConfig(no_event_timeout_us=200_000))
    assert s.stopped and "no events" in s.reason
    last = act.commands[-1]
    assert last[2] == 0.0 and last[3] & FLAG_SAFE_STOP
    assert abs(last[1] - 2_000_000) <= 2 * 5000 + 200_000 + 5000


def test_watchdog_event_storm(paper, recording):
    ev = recording.events[:50000].copy()
    storm = np.zeros(2_000_000, EVENT_DTYPE)
    storm["t"] = int(ev["t"][-1]) + 1 + np.arange(len(storm)) // 2000  # 2000 events per us
    storm["x"], storm["y"], storm["p"] = 5, 5, 1
    act = Recorder()
    s = run(chunks(np.concatenate([ev, storm])), act, paper, RuntimeConfig())
    assert s.stopped and "storm" in s.reason and act.commands[-1][2] == 0.0


def test_watchdog_estimate_out_of_range(paper, recording):
    act = Recorder()
    s = run(chunks(recording.events), act, paper, RuntimeConfig(v_max=0.05))
    assert s.stopped and "v_hat" in s.reason and act.commands[-1][2] == 0.0


def test_nan_never_sent(paper, recording):
    act = Recorder()
    s = run(chunks(recording.events[:200000]), act, paper, RuntimeConfig(), law=lambda t, a, b: float("nan"))
    assert s.stopped and "controller returned nan" in s.reason
    assert all(math.isfinite(c[2]) for c in act.commands)
    with pytest.raises(ActuatorError):
        pack_command(0, 0, float("nan"))


def test_udp_actuator_packet():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2)
    act = open_actuator(f"udp://127.0.0.1:{rx.getsockname()[1]}")
    assert isinstance(act, UdpActuator)
    act.send(7, 123456, 0.25, 0)
    data = rx.recv(64)
    assert len(data) == PACKET.size == 24
    assert unpack_command(data) == (7, 123456, 0.25, 0)
    act.close()
    rx.close()


def test_actuator_errors():
    with pytest.raises(ActuatorError, match="Quanser"):
        open_actuator("qcar")
    with pytest.raises(ActuatorError, match="unknown actuator"):
        open_actuator("can0")
    with pytest.raises(ActuatorError, match="HOST:PORT"):
        open_actuator("udp://nohost")
    with pytest.raises(ActuatorError, match="bad magic"):
        unpack_command(b"XXXX" + bytes(20))


def test_sim_actuator_moves_the_plant(paper):
    act = SimActuator(paper, paper.control.dt)
    for k in range(100):
        act.send(k, k * 5000, 0.1)
    assert act.history[-1][3] > 0.5  # a constant positive duty drives it forward


def test_cli_run_replay(tmp_path, recording, capsys):
    import json

    from ebvs_cert.cli.main import main
    from ebvs_cert.events.io import write_evt3

    f = tmp_path / "r.raw"
    write_evt3(f, recording.events)
    assert main(["run", "--source", str(f), "--actuator", "sim", "--log", str(tmp_path / "l.csv"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["windows"] > 1000 and not d["safe_stop"] and d["latency_us_p99"] > 0


def test_calibrate_from_recording(paper, tmp_path, capsys):
    """Open-loop recording with ground truth -> constants close to the simulator's own calibration."""
    import json

    from ebvs_cert.cli.main import main
    from ebvs_cert.events.io import write_evt3
    from ebvs_cert.sim.dvs import DvsCamera, DvsParams
    from ebvs_cert.sim.study import calibrate_alphas, random_oscillation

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
                 "--out", str(tmp_path / "setup.toml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    aq, al = calibrate_alphas(paper, DvsParams(seed=5))
    assert d["alpha_q"] == pytest.approx(aq, rel=0.1) and d["alpha_l"] == pytest.approx(al, rel=0.1)
    from ebvs_cert.setup import load_setup

    s = load_setup(tmp_path / "setup.toml")
    assert s.control.alpha_q == pytest.approx(d["alpha_q"])


@pytest.mark.slow
def test_sim_in_the_loop_settles_on_the_orbit(paper):
    """20 s of camera process + runtime over loopback in real time (law switched on the orbit's
    velocity): the orbit's amplitude within 10 % of a, its centre near 0, latency reported."""
    import dataclasses

    from ebvs_cert.runtime.simlink import sim_in_the_loop

    s = dataclasses.replace(paper, control=dataclasses.replace(paper.control, switch="reference"))
    r = sim_in_the_loop(s, duration=20.0)
    print({k: r[k] for k in ("amplitude", "center", "period", "orbit_error_rms", "latency_us_p50",
                             "latency_us_p99", "commands_received")})
    assert r["camera_error"] is None and r["commands_received"] >= 3900
    assert abs(r["amplitude"] - paper.orbit.a) <= 0.10 * paper.orbit.a
    assert abs(r["center"]) < 0.02
    assert abs(r["period"] - paper.orbit.period) <= 0.02 * paper.orbit.period
    assert 0 < r["latency_us_p50"] <= r["latency_us_p99"]


@pytest.mark.slow
def test_sim_in_the_loop_and_cut_stream(tmp_path):
    from ebvs_cert.runtime.simlink import sim_in_the_loop

    r = sim_in_the_loop(duration=8.0, log_path=str(tmp_path / "sil.csv"), silence_after=5.0)
    # the loop ran over loopback: every window answered, then the cut stream stopped the car
    assert r["windows"] >= 990 and r["commands_received"] >= 990
    assert r["safe_stop"] and "silent" in r["reason"]
    assert r["camera_error"] is None
    print(r)


def test_fused_words_path_equals_event_path(paper, recording, tmp_path):
    """Files are decoded and counted fused; the result equals the decoded-events path exactly."""
    from ebvs_cert.events.io import open_events, write_evt3

    f = tmp_path / "r.raw"
    write_evt3(f, recording.events)
    a, b = Recorder(), Recorder()
    sa = run(open_events(f, chunk_bytes=1 << 12), a, paper)          # fused words path
    sb = run(iter(list(open_events(f, chunk_bytes=1 << 12))), b, paper)  # decoded events path
    assert sa.events == sb.events == len(recording.events)
    assert [c[:2] for c in a.commands] == [c[:2] for c in b.commands]
    np.testing.assert_array_equal([c[2] for c in a.commands], [c[2] for c in b.commands])


def test_fused_path_long_silence_recount(paper, recording, tmp_path):
    """A chunk spanning more windows than the reused buffer (a 2 s silence) is recounted exactly."""
    from ebvs_cert.events.io import open_events, write_evt3

    ev = recording.events
    gap = ev[(ev["t"] < 1_000_000) | (ev["t"] > 3_000_000)]
    f = tmp_path / "g.raw"
    write_evt3(f, gap)
    cfg = RuntimeConfig(no_event_timeout_us=10_000_000)
    a, b = Recorder(), Recorder()
    run(open_events(f, chunk_bytes=1 << 12), a, paper, cfg)
    run(iter(list(open_events(f, chunk_bytes=1 << 12))), b, paper, cfg)
    assert len(a.commands) > 1000
    assert [c[:2] for c in a.commands] == [c[:2] for c in b.commands]
    np.testing.assert_array_equal([c[2] for c in a.commands], [c[2] for c in b.commands])


def test_udp_source_events_roundtrip(recording):
    """EVT 3.0 datagrams sent to the UDP source come back as the same events."""
    import threading

    from ebvs_cert.events.io import encode_evt3
    from ebvs_cert.runtime.sources import UdpEvt3Source

    ev = recording.events[:20000]
    src = UdpEvt3Source("127.0.0.1", 0, idle_timeout=0.5)
    data = encode_evt3(ev).astype("<u2").tobytes()

    def send():
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(0, len(data), 6001):  # odd sizes: words split across datagrams
            tx.sendto(data[i:i + 6001], src.address)
        tx.close()

    threading.Thread(target=send).start()
    got = np.concatenate(list(src))
    for f in ("t", "x", "y", "p"):
        np.testing.assert_array_equal(got[f], ev[f])
    assert src.time_us == int(ev["t"][-1])


def test_realtime_pacing_spins_and_restores_gc(paper, recording, tmp_path):
    """A paced replay takes the recording's own time (sleep, then spin), commands the same as
    an unpaced one, and leaves the garbage collector as it found it."""
    import gc
    import time

    from ebvs_cert.events.io import open_events, write_evt3
    from ebvs_cert.runtime.actuators import NullActuator
    from ebvs_cert.runtime.loop import RuntimeConfig, _pace_until, run

    ev = recording.events[recording.events["t"] < recording.events["t"][0] + 300_000]
    f = tmp_path / "p.raw"
    write_evt3(f, ev)
    span = (ev["t"][-1] - ev["t"][0]) * 1e-6
    logs = []
    for cfg in (RuntimeConfig(realtime=True), RuntimeConfig(realtime=True, spin_us=0), RuntimeConfig()):
        assert gc.isenabled()
        log = tmp_path / f"l{len(logs)}.csv"
        s = run(open_events(f, chunk_bytes=4096), NullActuator(), paper, cfg, log_path=log)
        assert gc.isenabled()
        if cfg.realtime:
            assert s.wall_seconds >= 0.95 * span
        logs.append(read_run_log(log)["u"])
    np.testing.assert_array_equal(logs[0], logs[2])
    np.testing.assert_array_equal(logs[1], logs[2])
    t0 = time.perf_counter()
    _pace_until(t0 + 0.01, 0.002)
    assert time.perf_counter() >= t0 + 0.01
    with pytest.raises(EventFormatError, match="spin_us"):
        RuntimeConfig(spin_us=-1)

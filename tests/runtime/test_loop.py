"""Runtime loop: replay, watchdog stops, never a NaN, fused words path, pacing, config errors."""

import dataclasses
import gc
import math
import sys
import time

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

from ebvs_cert.codegen import load
from ebvs_cert.events import (
    EVENT_DTYPE,
    count_arrays_numpy,
    encode_evt3,
    open_events,
    setup_kernels,
    write_evt3,
)
from ebvs_cert.exceptions import ActuatorError, ConfigError
from ebvs_cert.runtime.actuators import FLAG_SAFE_STOP, NullActuator, pack_command
from ebvs_cert.runtime.log import plot_run_log, read_run_log
from ebvs_cert.runtime.loop import RunSummary, RuntimeConfig, Watchdog, _pace_until, run, warm_up
from ebvs_cert.runtime.streaming import StreamingCounter

#: Correlation of the runtime's commands with the simulator's (window edges differ by the
#: first event's time, so a few boundary events change windows).
REPLAY_CORRELATION = 0.99


def calibrated(paper, recording):
    aq, al = recording.alphas
    return dataclasses.replace(paper, control=dataclasses.replace(paper.control, alpha_q=aq, alpha_l=al))


def test_replay_matches_simulated_commands(paper, recording, tmp_path, recorder, chunks):
    """The runtime on the simulator's own events, with its constants, gives its commands."""
    setup = calibrated(paper, recording)
    act = recorder()
    log = tmp_path / "run.csv"
    s = run(chunks(recording.events), act, setup, RuntimeConfig(), log_path=log)
    assert not s.stopped and s.windows >= len(recording.t) - 1
    u_rt = np.array([c[2] for c in act.commands])
    # window k's command is the simulator's command of window k + 1 (computed from windows <= k)
    n = min(len(u_rt), len(recording.u)) - 1
    assert np.corrcoef(u_rt[:n], recording.u[1:n + 1])[0, 1] > REPLAY_CORRELATION
    assert all(math.isfinite(c[2]) and abs(c[2]) <= 1.0 for c in act.commands)
    L = read_run_log(log)
    assert len(L["u"]) == s.windows and set(L["status"]) == {"ok"}
    plot_run_log(log, str(tmp_path / "run.png"))
    assert (tmp_path / "run.png").stat().st_size > 5000


def test_replay_commands_by_value(paper, recording, recorder, chunks):
    """Each command equals, exactly, the law on alpha times the median of the window counts.

    The oracle counts with :func:`count_arrays_numpy` (not the streaming counter) and
    filters with numpy: a gain, offset or off-by-one-window error in the loop shows here."""
    setup = calibrated(paper, recording)
    cfg = RuntimeConfig()
    act = recorder()
    run(chunks(recording.events), act, setup, cfg)
    W = int(round(setup.control.dt * 1e6))
    counts, t0 = count_arrays_numpy(recording.events, setup_kernels(setup), W)
    law = load(setup)
    aq, al = recording.alphas
    want_u, want_t = [], []
    for k in range(len(counts)):
        h = counts[max(0, k + 1 - setup.control.median):k + 1]  # cfg.median None: the setup's
        mq, ml = (float(np.sort(h[:, j])[len(h) // 2]) for j in (0, 1))  # upper median while filling
        u = float(law((k + 1) * W * 1e-6, aq * mq, al * ml))
        want_u.append(min(max(u, -cfg.u_max), cfg.u_max))
        want_t.append(t0 + (k + 1) * W)
    assert [c[0] for c in act.commands] == list(range(len(counts)))
    assert [c[1] for c in act.commands] == want_t
    np.testing.assert_array_equal([c[2] for c in act.commands], want_u)
    assert all(c[3] == 0 for c in act.commands)


def test_watchdog_stops_when_events_stop(paper, recording, recorder, chunks):
    ev = recording.events
    cut = ev[(ev["t"] < 2_000_000) | (ev["t"] > 2_600_000)]  # 600 ms of silence
    act = recorder()
    s = run(chunks(cut), act, paper, RuntimeConfig(no_event_timeout_us=200_000))
    assert s.stopped and "no events" in s.reason
    last = act.commands[-1]
    assert last[2] == 0.0 and last[3] & FLAG_SAFE_STOP
    assert abs(last[1] - 2_000_000) <= 2 * 5000 + 200_000 + 5000


def test_watchdog_event_storm(paper, recording, recorder, chunks):
    ev = recording.events[:50000].copy()
    storm = np.zeros(2_000_000, EVENT_DTYPE)
    storm["t"] = int(ev["t"][-1]) + 1 + np.arange(len(storm)) // 2000  # 2000 events per us
    storm["x"], storm["y"], storm["p"] = 5, 5, 1
    act = recorder()
    s = run(chunks(np.concatenate([ev, storm])), act, paper, RuntimeConfig())
    assert s.stopped and "storm" in s.reason and act.commands[-1][2] == 0.0


def test_watchdog_estimate_out_of_range(paper, recording, recorder, chunks):
    act = recorder()
    s = run(chunks(recording.events), act, paper, RuntimeConfig(v_max=0.05))
    assert s.stopped and "v_hat" in s.reason and act.commands[-1][2] == 0.0


def test_watchdog_reasons():
    dog = Watchdog(RuntimeConfig(), 5000)
    assert dog.check(0, 100, 0.1, 0.5) is None
    assert "no events" in dog.check(300_000, 100, 0.1, 0.5)
    assert "storm" in dog.check(0, 1_000_000, 0.1, 0.5)
    assert "non-finite" in dog.check(0, 100, math.nan, 0.5)
    assert "xv_hat" in dog.check(0, 100, 2.0, 0.5)
    assert "v_hat" in dog.check(0, 100, 0.1, -4.0)


def test_nan_never_sent(paper, recording, recorder, chunks):
    act = recorder()
    s = run(chunks(recording.events[:200000]), act, paper, RuntimeConfig(), law=lambda t, a, b: float("nan"))
    assert s.stopped and "controller returned nan" in s.reason
    assert all(math.isfinite(c[2]) for c in act.commands)
    with pytest.raises(ActuatorError):
        pack_command(0, 0, float("nan"))


def test_fused_words_path_equals_event_path(paper, recording, tmp_path, recorder):
    """Files are decoded and counted fused; the result equals the decoded-events path exactly."""
    f = tmp_path / "r.raw"
    write_evt3(f, recording.events)
    a, b = recorder(), recorder()
    sa = run(open_events(f, chunk_bytes=1 << 12), a, paper)          # fused words path
    sb = run(iter(list(open_events(f, chunk_bytes=1 << 12))), b, paper)  # decoded events path
    assert sa.events == sb.events == len(recording.events)
    assert [c[:2] for c in a.commands] == [c[:2] for c in b.commands]
    np.testing.assert_array_equal([c[2] for c in a.commands], [c[2] for c in b.commands])


def test_fused_path_long_silence_recount(paper, recording, tmp_path, recorder):
    """A chunk spanning more windows than the reused buffer (a 2 s silence) is recounted exactly."""
    ev = recording.events
    gap = ev[(ev["t"] < 1_000_000) | (ev["t"] > 3_000_000)]
    f = tmp_path / "g.raw"
    write_evt3(f, gap)
    cfg = RuntimeConfig(no_event_timeout_us=10_000_000)
    a, b = recorder(), recorder()
    run(open_events(f, chunk_bytes=1 << 12), a, paper, cfg)
    run(iter(list(open_events(f, chunk_bytes=1 << 12))), b, paper, cfg)
    assert len(a.commands) > 1000
    assert [c[:2] for c in a.commands] == [c[:2] for c in b.commands]
    np.testing.assert_array_equal([c[2] for c in a.commands], [c[2] for c in b.commands])


def test_realtime_pacing_spins_and_restores_gc(paper, recording, tmp_path):
    """A paced replay takes the recording's own time (sleep, then spin), commands the same as
    an unpaced one, and leaves the garbage collector as it found it."""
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
    with pytest.raises(ConfigError, match="spin_us"):
        RuntimeConfig(spin_us=-1)


@pytest.mark.parametrize("kw, match", [({"median": 4}, "odd"), ({"median": 0}, "odd"),
                                       ({"u_max": 0.0}, "positive"), ({"no_event_timeout_us": 0}, "positive"),
                                       ({"storm_rate": -1.0}, "positive"), ({"spin_us": -1.0}, "spin_us")])
def test_bad_runtime_config(kw, match):
    with pytest.raises(ConfigError, match=match):
        RuntimeConfig(**kw)


def test_run_summary_is_frozen_and_plain(paper, recording, recorder, chunks):
    s = run(chunks(recording.events[:100000]), recorder(), paper)
    assert isinstance(s, RunSummary) and isinstance(s.latency_us, tuple) and len(s.latency_us) == s.windows
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.windows = 0
    d = s.to_dict()
    assert d["windows"] == s.windows and d["events"] == 100000 and d["safe_stop"] is False
    assert 0 < d["latency_us_p50"] <= d["latency_us_p99"] <= d["latency_us_max"]
    assert RunSummary().to_dict()["latency_us_max"] == 0.0


def _loaded_signatures():
    """Every numba kernel of the package and how many compiled signatures it holds now."""
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("ebvs_cert."):
            for attr, obj in vars(mod).items():
                if isinstance(obj, CPUDispatcher):
                    out[f"{name}.{attr}"] = len(obj.signatures)
    return out


@pytest.mark.parametrize("fused", [True, False])
def test_warm_up_leaves_nothing_to_load_on_the_first_chunk(paper, recording, fused):
    """After warm_up, counting a real stream (EVT 3.0 words, or decoded events) and the law
    load no further kernel: numba's first call, about a second, is not spent on the stream."""
    law = load(paper)
    assert warm_up(paper, law, fused) > 0
    before = _loaded_signatures()
    W = int(round(paper.control.dt * 1e6))
    counter = StreamingCounter(setup_kernels(paper), W, width=paper.camera.width, height=paper.camera.height)
    ev = recording.events[:20000]
    # then, after a silence longer than the counter's buffer, one more event
    late = ev[-1:].copy()
    late["t"] += 500 * W
    if fused:
        st, words = np.zeros(8, np.int64), encode_evt3(np.concatenate([ev, late]))
        cut = len(encode_evt3(ev))  # the encoding of a prefix is a prefix of the encoding
        windows = list(counter.feed_evt3_words(words[:cut], st)) + list(counter.feed_evt3_words(words[cut:], st))
    else:
        windows = list(counter.feed(ev)) + list(counter.feed(late))
    law(0.1, 0.0, 0.1)
    assert windows and windows[-1][0] >= 500 and _loaded_signatures() == before


def test_the_law_clock_is_the_window_grid(paper, recording, recorder, chunks):
    """The runtime asks law (8) at the end of window k, t = (k + 1) dt from the stream's first event,
    whatever that event's time stamp: grid phase 0, the phase certify proves and marks."""
    seen = []
    real = load(paper)
    events = recording.events[:300000].copy()
    events["t"] += 1234  # the first event off any grid of t = 0
    act = recorder()
    run(chunks(events), act, paper, RuntimeConfig(), law=lambda t, a, b: seen.append(t) or real(t, a, b))
    W = round(paper.control.dt * 1e6)
    calls = seen[1:]  # the first is the warm-up's, before the stream
    assert seen[0] == 0.0 and len(calls) > 10
    assert calls == [(k + 1) * W * 1e-6 for k in range(len(calls))]

import numpy as np
import pytest

from ebvs_cert.events import EVENT_DTYPE, encode_evt3, write_evt3
from ebvs_cert.exceptions import EventFormatError

evt3 = pytest.importorskip("evt3")


def _events(n, t_max, seed=0):
    rng = np.random.default_rng(seed)
    ev = np.empty(n, EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, t_max, n))
    ev["x"] = rng.integers(0, 1280, n)
    ev["y"] = rng.integers(0, 720, n)
    ev["p"] = np.where(rng.random(n) < 0.5, 1, -1)
    return ev


@pytest.mark.parametrize("t_max", [5_000, 40_000_000])  # the second crosses the 24-bit wrap twice
def test_roundtrip_with_independent_decoder(tmp_path, t_max):
    ev = _events(200_000, t_max)
    path = tmp_path / "x.raw"
    write_evt3(path, ev)
    d = evt3.decode_file(str(path))
    assert len(d) == len(ev)
    np.testing.assert_array_equal(d.t.astype(np.int64), ev["t"])
    np.testing.assert_array_equal(d.x, ev["x"])
    np.testing.assert_array_equal(d.y, ev["y"])
    np.testing.assert_array_equal(d.p.astype(int), (ev["p"] > 0).astype(int))


def test_simulated_events_roundtrip(tmp_path):
    from ebvs_cert.sim.closed_loop import SimConfig, simulate

    r = simulate(cfg=SimConfig(duration=1.0, store_events=True))
    write_evt3(tmp_path / "s.raw", r.events)
    d = evt3.decode_file(str(tmp_path / "s.raw"))
    assert len(d) == r.events_total == len(r.events)
    np.testing.assert_array_equal(d.t.astype(np.int64), r.events["t"])


def test_unsorted_rejected():
    ev = _events(10, 1000)[::-1]
    with pytest.raises(EventFormatError, match="sorted"):
        encode_evt3(ev)

"""Event sources: EVT 3.0 over UDP, and the live cameras against stand-ins of their libraries
(no camera here): the adapters' conversions, sizes, errors, and the runtime stopping the car
when a live stream ends."""

import socket
import sys
import threading
import types

import numpy as np
import pytest

from ebvs_cert.events import encode_evt3
from ebvs_cert.exceptions import EventFormatError
from ebvs_cert.runtime.actuators import NullActuator
from ebvs_cert.runtime.loop import run
from ebvs_cert.runtime.protocols import Source, WordSource
from ebvs_cert.runtime.sources import Evk4Source, MetavisionSource, UdpEvt3Source, open_source


def polarity(n, t0, on_name="on", width=640, height=480):
    rng = np.random.default_rng(t0)
    ev = np.zeros(n, [("t", "<u8"), ("x", "<u2"), ("y", "<u2"), (on_name, "?" if on_name == "on" else "<i2")])
    ev["t"] = t0 + np.arange(n) * 3
    ev["x"], ev["y"] = rng.integers(0, width, n), rng.integers(0, height, n)
    ev[on_name] = rng.random(n) < 0.5
    return ev


@pytest.fixture
def fake_nd(monkeypatch):
    """neuromorphic_drivers with one device: packets of both API generations, and gaps."""
    chunks = [polarity(500, 1000), polarity(300, 3000), polarity(400, 5000)]

    class Device:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def properties(self):
            return types.SimpleNamespace(width=640, height=480)

        def __iter__(self):
            yield "status", {"dvs_events": chunks[0]}  # older releases: a dict
            yield "status", None
            yield "status", types.SimpleNamespace(polarity_events=chunks[1])  # newer: attributes
            yield "status", types.SimpleNamespace(polarity_events=chunks[1][:0])
            yield "status", {"dvs_events": chunks[2]}

    nd = types.ModuleType("neuromorphic_drivers")
    nd.opened = []
    nd.open = lambda serial=None: nd.opened.append(serial) or Device()
    monkeypatch.setitem(sys.modules, "neuromorphic_drivers", nd)
    return nd, chunks


def test_evk4_source_converts_both_packet_kinds(fake_nd):
    nd, chunks = fake_nd
    src = open_source("evk4")
    assert isinstance(src, Evk4Source) and src.live
    got = np.concatenate(list(src))
    want = np.concatenate(chunks)
    assert nd.opened == [None] and (src.width, src.height) == (640, 480)
    np.testing.assert_array_equal(got["t"], want["t"])
    np.testing.assert_array_equal(got["x"], want["x"])
    np.testing.assert_array_equal(got["p"], np.where(want["on"], 1, -1))


def test_runtime_on_a_live_source_stops_the_car_when_it_ends(fake_nd, paper):
    act = NullActuator()
    s = run(open_source("evk4"), act, paper)
    assert s.events == 1200 and s.stopped and "went silent" in s.reason


def test_metavision_source(monkeypatch):
    chunks = [polarity(200, 10, "p"), polarity(0, 20, "p"), polarity(100, 900, "p")]

    class EventsIterator:
        def __init__(self, input_path, delta_t):
            assert input_path == "" and delta_t == 1000

        def get_size(self):
            return 720, 1280

        def __iter__(self):
            return iter(chunks)

    mod = types.ModuleType("metavision_core.event_io")
    mod.EventsIterator = EventsIterator
    monkeypatch.setitem(sys.modules, "metavision_core", types.ModuleType("metavision_core"))
    monkeypatch.setitem(sys.modules, "metavision_core.event_io", mod)
    src = open_source("metavision")
    assert isinstance(src, MetavisionSource)
    got = np.concatenate(list(src))
    assert len(got) == 300 and (src.width, src.height) == (1280, 720)
    np.testing.assert_array_equal(got["p"], np.where(np.concatenate(chunks)["p"] > 0, 1, -1))


def test_camera_libraries_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "neuromorphic_drivers", None)
    monkeypatch.setitem(sys.modules, "metavision_core", None)
    with pytest.raises(EventFormatError, match="pip install neuromorphic_drivers"):
        open_source("evk4")  # at opening, not in the middle of the loop
    with pytest.raises(EventFormatError, match="Metavision"):
        open_source("metavision")


def test_udp_source_events_roundtrip(recording):
    """EVT 3.0 datagrams sent to the UDP source come back as the same events."""
    ev = recording.events[:20000]
    src = UdpEvt3Source("127.0.0.1", 0, idle_timeout=0.5)
    assert isinstance(src, WordSource) and src.format == "evt3"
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


def test_bad_udp_address():
    with pytest.raises(EventFormatError, match="HOST:PORT"):
        open_source("udp://:x")


def test_sources_satisfy_the_protocol(fake_nd):
    assert isinstance(open_source("evk4"), Source) and not isinstance(open_source("evk4"), WordSource)

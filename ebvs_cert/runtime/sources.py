"""Event sources for the runtime: files, EVT 3.0 over UDP, live cameras (optional extras).

* a file path: any format :func:`ebvs_cert.events.io.open_events` reads, in small chunks;
* ``udp://HOST:PORT``: EVT 3.0 words in datagrams (the simulator's camera process sends
  these), decoded with the same stateful decoder as files; the source ends after
  ``idle_timeout`` seconds without a datagram;
* ``evk4``: a Prophesee EVK4 over USB through ``neuromorphic-drivers`` (pip install
  neuromorphic_drivers), imported only when asked for;
* ``metavision``: the Metavision SDK's camera, when importable.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import numpy as np

from ..events.io import decode_words, open_events
from ..events.types import EVENT_DTYPE
from ..exceptions import EventFormatError

__all__ = ["open_source", "UdpEvt3Source", "Evk4Source", "MetavisionSource", "udp_evt3_source", "evk4_source",
           "metavision_source"]


class UdpEvt3Source:
    """Event chunks from EVT 3.0 datagrams sent to HOST:PORT; the socket is bound on creation,
    so a sender started afterwards loses nothing. Iteration ends after ``idle_timeout`` s of silence."""

    live = True  # the runtime treats the end of this stream as silence: a watchdog stop

    def __init__(self, host: str, port: int, width: int = 1280, height: int = 720, idle_timeout: float = 0.2,
                 start_timeout: float = 60.0):
        self.width, self.height, self.idle_timeout = width, height, idle_timeout
        self.start_timeout = start_timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise EventFormatError(f"cannot listen for events on udp://{host}:{port}: {exc}") from exc
        self.address = self.sock.getsockname()
        self.datagrams = 0
        self.time_us: int | None = None  # the decoder's current time: time words advance it too

    format = "evt3"

    def word_chunks(self) -> Iterator[np.ndarray]:
        """The raw EVT 3.0 words of each datagram (the runtime decodes and counts them fused)."""
        self.sock.settimeout(self.start_timeout)
        carry = b""
        try:
            while True:
                try:
                    data = self.sock.recv(1 << 16)
                except TimeoutError:
                    return
                self.last_read_ns = time.perf_counter_ns()
                if self.datagrams == 0:
                    self.sock.settimeout(self.idle_timeout)
                self.datagrams += 1
                buf = carry + data
                k = len(buf) - len(buf) % 2
                carry = buf[k:]
                yield np.frombuffer(buf[:k], "<u2")
        finally:
            self.sock.close()

    def __iter__(self) -> Iterator[np.ndarray]:
        """Decoded event chunks, one per datagram; ``time_us`` follows the stream's time words."""
        st = np.zeros(8, np.int64)
        bufs = None
        for words in self.word_chunks():
            ev, bufs = decode_words("evt3", words, st, self.width, self.height, bufs)
            if st[6]:
                self.time_us = int((st[5] << 24) | (st[0] << 12) | st[1])
            yield ev


def udp_evt3_source(host: str, port: int, width: int = 1280, height: int = 720,
                    idle_timeout: float = 0.2) -> UdpEvt3Source:
    return UdpEvt3Source(host, port, width, height, idle_timeout)


def _polarity_chunk(ev, on_field: str) -> np.ndarray:
    out = np.empty(len(ev), EVENT_DTYPE)
    out["t"], out["x"], out["y"] = ev["t"], ev["x"], ev["y"]
    out["p"] = np.where(np.asarray(ev[on_field]) > 0, 1, -1)
    return out


class Evk4Source:
    """Live events of a Prophesee EVK4 through ``neuromorphic-drivers`` (imported on creation,
    the camera opened on iteration). Packets of both API generations are read: a dict with
    ``"dvs_events"`` (older releases) or ``packet.polarity_events`` (newer); fields t, x, y, on.
    The sensor size comes from ``device.properties()``."""

    live = True  # the end of a live stream is silence: the runtime stops the car
    idle_timeout = 0.2

    def __init__(self, serial: str | None = None, width: int = 1280, height: int = 720) -> None:
        try:
            import neuromorphic_drivers as nd  # type: ignore[import-not-found]
        except ImportError as exc:
            raise EventFormatError(
                "live EVK4 input needs neuromorphic-drivers: pip install neuromorphic_drivers"
            ) from exc
        self._nd, self.serial = nd, serial
        self.width, self.height = width, height

    def __iter__(self) -> Iterator[np.ndarray]:
        with self._nd.open(serial=self.serial) as device:
            props = getattr(device, "properties", None)
            if callable(props):
                p = props()
                self.width = int(getattr(p, "width", self.width))
                self.height = int(getattr(p, "height", self.height))
            for _status, packet in device:
                if packet is None:
                    continue
                if isinstance(packet, dict):
                    ev = packet.get("dvs_events")
                else:
                    ev = getattr(packet, "polarity_events", None)
                if ev is None or not len(ev):
                    continue
                yield _polarity_chunk(ev, "on")


def evk4_source(serial: str | None = None) -> Evk4Source:
    return Evk4Source(serial)


class MetavisionSource:
    """Live events through the Metavision SDK's ``EventsIterator`` (the first camera found),
    in 1 ms slices; fields t, x, y, p. Imported on creation."""

    live = True
    idle_timeout = 0.2

    def __init__(self, delta_t_us: int = 1000, width: int = 1280, height: int = 720) -> None:
        try:
            from metavision_core.event_io import EventsIterator  # type: ignore[import-not-found]
        except ImportError as exc:
            raise EventFormatError("the Metavision SDK is not importable (it is not on PyPI)") from exc
        self._iterator, self.delta_t_us = EventsIterator, delta_t_us
        self.width, self.height = width, height

    def __iter__(self) -> Iterator[np.ndarray]:
        it = self._iterator(input_path="", delta_t=self.delta_t_us)
        size = getattr(it, "get_size", None)
        if callable(size):
            self.height, self.width = (int(v) for v in size())
        for ev in it:
            if len(ev):
                yield _polarity_chunk(ev, "p")


def metavision_source() -> MetavisionSource:
    return MetavisionSource()


def open_source(spec: str, width: int = 1280, height: int = 720, chunk_bytes: int = 1 << 12,
                idle_timeout: float = 0.2):
    """A file path, udp://HOST:PORT, evk4 or metavision."""
    if spec.startswith("udp://"):
        host, _, port = spec[6:].rpartition(":")
        if not host or not port.isdigit():
            raise EventFormatError(f"event source must be udp://HOST:PORT, got {spec!r}")
        return udp_evt3_source(host, int(port), width, height, idle_timeout=idle_timeout)
    if spec == "evk4":
        return Evk4Source(width=width, height=height)
    if spec == "metavision":
        return MetavisionSource(width=width, height=height)
    return open_events(spec, chunk_bytes=chunk_bytes)

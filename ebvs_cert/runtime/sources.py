"""Event sources for the runtime: files, EVT 3.0 over UDP, live cameras (optional extras).

* a file path: any format :func:`ebvs_cert.events.open_events` reads, in small chunks;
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
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from ..events import EVENT_DTYPE, decode_words, open_events
from ..exceptions import EventFormatError

__all__ = ["open_source", "UdpEvt3Source", "Evk4Source", "MetavisionSource", "udp_evt3_source", "evk4_source",
           "metavision_source"]


class UdpEvt3Source:
    """Event chunks from EVT 3.0 datagrams sent to HOST:PORT.

    The socket is bound on creation, so a sender started afterwards loses nothing; a word
    split across datagrams is joined. Iteration ends after ``idle_timeout`` s of silence
    (``start_timeout`` s before the first datagram). ``address`` is the bound (host, port).

    Parameters
    ----------
    host : str
        Address to listen on (``127.0.0.1`` for loopback).
    port : int
        UDP port; 0 picks a free one (see ``address``).
    width, height : int
        Sensor size [px]; events outside it are dropped by the decoder.
    idle_timeout : float
        Silence [s] after which the stream is over.
    start_timeout : float
        Wait [s] for the first datagram.
    """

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
        """The raw EVT 3.0 words of each datagram (the runtime decodes and counts them fused).

        Yields
        ------
        numpy.ndarray
            ``uint16`` words; ``last_read_ns`` is the datagram's arrival.
        """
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
        """Decoded event chunks, one per datagram; ``time_us`` follows the stream's time words.

        Yields
        ------
        numpy.ndarray
            Events (:data:`~ebvs_cert.events.EVENT_DTYPE`).
        """
        st = np.zeros(8, np.int64)
        bufs = None
        for words in self.word_chunks():
            ev, bufs = decode_words("evt3", words, st, self.width, self.height, bufs)
            if st[6]:
                self.time_us = int((st[5] << 24) | (st[0] << 12) | st[1])
            yield ev


def udp_evt3_source(host: str, port: int, width: int = 1280, height: int = 720,
                    idle_timeout: float = 0.2) -> UdpEvt3Source:
    """A :class:`UdpEvt3Source` listening on HOST:PORT.

    Parameters
    ----------
    host : str
        Address to listen on.
    port : int
        UDP port (0: a free one).
    width, height : int
        Sensor size [px].
    idle_timeout : float
        Silence [s] after which the stream is over.

    Returns
    -------
    UdpEvt3Source
        The bound source.
    """
    return UdpEvt3Source(host, port, width, height, idle_timeout)


def _polarity_chunk(ev: Any, on_field: str) -> np.ndarray:
    """A driver's packet (fields t, x, y and a polarity ``on_field``) as EVENT_DTYPE."""
    out = np.empty(len(ev), EVENT_DTYPE)
    out["t"], out["x"], out["y"] = ev["t"], ev["x"], ev["y"]
    out["p"] = np.where(np.asarray(ev[on_field]) > 0, 1, -1)
    return out


class Evk4Source:
    """Live events of a Prophesee EVK4 through ``neuromorphic-drivers`` (imported on creation,
    the camera opened on iteration). Packets of both API generations are read: a dict with
    ``"dvs_events"`` (older releases) or ``packet.polarity_events`` (newer); fields t, x, y, on.
    The sensor size comes from ``device.properties()``.

    Parameters
    ----------
    serial : str, optional
        The camera's serial number; None: the first one found.
    width, height : int
        Sensor size [px] until the device reports its own.
    """

    live = True  # the end of a live stream is silence: the runtime stops the car
    idle_timeout = 0.2

    def __init__(self, serial: str | None = None, width: int = 1280, height: int = 720) -> None:
        try:
            import neuromorphic_drivers as nd
        except ImportError as exc:
            raise EventFormatError(
                "live EVK4 input needs neuromorphic-drivers: pip install neuromorphic_drivers"
            ) from exc
        self._nd, self.serial = nd, serial
        self.width, self.height = width, height

    def __iter__(self) -> Iterator[np.ndarray]:
        """Open the camera and give its events, packet by packet.

        Yields
        ------
        numpy.ndarray
            Events (:data:`~ebvs_cert.events.EVENT_DTYPE`); empty packets are skipped.
        """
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
    """An :class:`Evk4Source`.

    Parameters
    ----------
    serial : str, optional
        The camera's serial number; None: the first one found.

    Returns
    -------
    Evk4Source
        The source (the camera opens when iterated).
    """
    return Evk4Source(serial)


class MetavisionSource:
    """Live events through the Metavision SDK's ``EventsIterator`` (the first camera found),
    in 1 ms slices; fields t, x, y, p. Imported on creation.

    Parameters
    ----------
    delta_t_us : int
        Length of the SDK's slices [us].
    width, height : int
        Sensor size [px] until the SDK reports its own.
    """

    live = True
    idle_timeout = 0.2

    def __init__(self, delta_t_us: int = 1000, width: int = 1280, height: int = 720) -> None:
        try:
            from metavision_core.event_io import EventsIterator
        except ImportError as exc:
            raise EventFormatError("the Metavision SDK is not importable (it is not on PyPI)") from exc
        self._iterator, self.delta_t_us = EventsIterator, delta_t_us
        self.width, self.height = width, height

    def __iter__(self) -> Iterator[np.ndarray]:
        """Open the camera and give its events, slice by slice.

        Yields
        ------
        numpy.ndarray
            Events (:data:`~ebvs_cert.events.EVENT_DTYPE`); empty slices are skipped.
        """
        it = self._iterator(input_path="", delta_t=self.delta_t_us)
        size = getattr(it, "get_size", None)
        if callable(size):
            self.height, self.width = (int(v) for v in size())
        for ev in it:
            if len(ev):
                yield _polarity_chunk(ev, "p")


def metavision_source() -> MetavisionSource:
    """A :class:`MetavisionSource` on the first camera found.

    Returns
    -------
    MetavisionSource
        The source (the camera opens when iterated).
    """
    return MetavisionSource()


def open_source(spec: str, width: int = 1280, height: int = 720, chunk_bytes: int = 1 << 12,
                idle_timeout: float = 0.2) -> Iterable[np.ndarray]:
    """The event source a specification names.

    Parameters
    ----------
    spec : str
        A file path, ``udp://HOST:PORT``, ``evk4`` or ``metavision``.
    width, height : int
        Sensor size [px] of the UDP and live sources (a file's header gives its own).
    chunk_bytes : int
        Read size of a file [bytes] (small: the loop's latency includes a read).
    idle_timeout : float
        Silence [s] after which a UDP stream is over.

    Returns
    -------
    Source
        An iterable of event chunks (see :mod:`ebvs_cert.runtime.protocols`).

    Raises
    ------
    EventFormatError
        For a malformed address, a missing camera library or an unreadable file.
    """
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

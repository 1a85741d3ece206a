"""What the runtime loop needs of an event source and of an actuator.

:func:`ebvs_cert.runtime.loop.run` takes any iterable of event chunks as its source
(:class:`Source`); a source that also offers the raw EVT 3.0 words (:class:`WordSource`)
is decoded and counted in one compiled pass. Optional attributes the loop reads where a
source has them:

* ``live`` (bool): the end of the stream is silence, a watchdog stop;
* ``idle_timeout`` (float, s): how long a live source waited before it ended;
* ``time_us`` (int or None): the stream's current time (time words advance it too);
* ``last_read_ns`` (int): :func:`time.perf_counter_ns` when the last bytes were read.

An actuator (:class:`Actuator`) takes one command per window; the wire format of the
command is :data:`ebvs_cert.runtime.actuators.PACKET`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Source", "WordSource", "Actuator"]


@runtime_checkable
class Source(Protocol):
    """Chunks of events (structured arrays of :data:`ebvs_cert.events.EVENT_DTYPE`), in time order."""

    def __iter__(self) -> Iterator[np.ndarray]:
        """The event chunks.

        Yields
        ------
        numpy.ndarray
            Events with fields t [us], x, y [px], p (+1 / -1); a chunk may be empty.
        """
        ...


@runtime_checkable
class WordSource(Source, Protocol):
    """A source that also gives its raw EVT 3.0 words (``format == "evt3"``)."""

    format: str
    """The stream's encoding; the fused path is taken for ``"evt3"``."""

    def word_chunks(self) -> Iterator[np.ndarray]:
        """The raw words of the stream, chunk by chunk.

        Yields
        ------
        numpy.ndarray
            ``uint16`` EVT 3.0 words; a word is never split across chunks.
        """
        ...


@runtime_checkable
class Actuator(Protocol):
    """Where the duty command of each window goes."""

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        """Apply (or transmit) one command.

        Parameters
        ----------
        seq : int
            Window counter, 0, 1, 2, ...
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command, already saturated and finite.
        flags : int
            Bit 0: safe stop (u is 0); bit 1: the watchdog tripped.
        """
        ...

    def close(self) -> None:
        """Release the device or socket (a car is left stopped)."""
        ...

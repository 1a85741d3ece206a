"""Writing events: Prophesee RAW EVT 3.0 and uncompressed AEDAT 4.

The EVT 3.0 writer emits EVT_TIME_HIGH when the high part changes, EVT_TIME_LOW when the
low part changes, EVT_ADDR_Y when the row changes, then one EVT_ADDR_X per event (no
vectors), after an ASCII header ``% key value`` ended by ``% end``. Timestamps wrap every
2^24 us, as a camera's do; readers unwrap them (:mod:`~ebvs_cert.events.evt3`).

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.events.types import EVENT_DTYPE
>>> ev = np.zeros(2, EVENT_DTYPE)
>>> ev["t"], ev["x"], ev["y"], ev["p"] = [4098, 4098], [7, 8], [5, 5], [1, -1]
>>> [hex(w) for w in encode_evt3(ev)]
['0x8001', '0x6002', '0x5', '0x2807', '0x2008']
"""

from __future__ import annotations

import os
import struct

import numpy as np

from ..exceptions import EventFormatError
from .evt3 import ADDR_X, ADDR_Y, TIME_HIGH, TIME_LOW
from .header import AEDAT4_MAGIC

__all__ = ["encode_evt3", "evt3_header", "write_evt3", "write_aedat4"]


def encode_evt3(events: np.ndarray) -> np.ndarray:
    """The EVT 3.0 words of time-sorted events.

    Parameters
    ----------
    events : numpy.ndarray
        Structured array with fields t [us] (sorted, non-negative), x, y (< 2048), p (> 0 ON).

    Returns
    -------
    numpy.ndarray
        uint16 words.
    """
    t = np.asarray(events["t"], dtype=np.int64)
    if len(t) and (np.any(np.diff(t) < 0) or t[0] < 0):
        raise EventFormatError("events must be sorted by non-negative timestamp")
    x = np.asarray(events["x"], dtype=np.int64)
    y = np.asarray(events["y"], dtype=np.int64)
    p = np.asarray(events["p"])
    if len(t) and (x.max() >= 2048 or y.max() >= 2048):
        raise EventFormatError("EVT 3.0 addresses are 11 bits: x, y < 2048")
    t24 = t & 0xFFFFFF
    th, tl = t24 >> 12, t24 & 0xFFF
    first = np.zeros(len(t), bool)
    if len(t):
        first[0] = True
    new_th = first | np.r_[False, (t >> 12)[1:] != (t >> 12)[:-1]]
    new_tl = new_th | np.r_[False, tl[1:] != tl[:-1]]
    new_y = first | new_th | np.r_[False, y[1:] != y[:-1]]
    n_words = new_th.astype(np.int64) + new_tl + new_y + 1
    end = np.cumsum(n_words)
    start = end - n_words
    out = np.empty(int(end[-1]) if len(t) else 0, dtype=np.uint16)
    pos = start.copy()
    for mask, word in (
        (new_th, (TIME_HIGH << 12) | th),
        (new_tl, (TIME_LOW << 12) | tl),
        (new_y, (ADDR_Y << 12) | (y & 0x7FF)),
    ):
        out[pos[mask]] = word[mask]
        pos += mask
    out[pos] = (ADDR_X << 12) | ((p > 0).astype(np.int64) << 11) | (x & 0x7FF)
    return out


def evt3_header(width: int = 1280, height: int = 720) -> bytes:
    """The ASCII header of an EVT 3.0 RAW file.

    Parameters
    ----------
    width, height : int
        Sensor size [px].

    Returns
    -------
    bytes
        ``% key value`` lines ended by ``% end``.
    """
    return (
        "% evt 3.0\n"
        f"% format EVT3;height={height};width={width}\n"
        f"% geometry {width}x{height}\n"
        "% generator ebvs_cert simulator\n"
        "% end\n"
    ).encode()


def write_evt3(path: str | os.PathLike[str], events: np.ndarray, width: int = 1280, height: int = 720,
               append: bool = False) -> int:
    """Write events to an EVT 3.0 RAW file.

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    events : numpy.ndarray
        Time-sorted events (fields t [us], x, y, p), as for :func:`encode_evt3`.
    width, height : int
        Sensor size written in the header [px].
    append : bool
        Append the words to an existing file (written by this function, its header kept; the
        events must not be earlier than the file's): a long recording written chunk by chunk.

    Returns
    -------
    int
        Bytes written.
    """
    words = encode_evt3(events).astype("<u2").tobytes()
    data = words if append else evt3_header(width, height) + words
    with open(path, "ab" if append else "wb") as fh:
        fh.write(data)
    return len(data)


def _aedat4_ioheader(width: int, height: int) -> bytes:
    """The IOHeader flatbuffer (no compression, no data table) with one event stream 0."""
    xml = ('<dv version="2.0"><node name="outInfo" path="/mainloop/Recorder/outInfo/">'
           '<node name="0" path="/mainloop/Recorder/outInfo/0/">'
           '<attr key="compression" type="string">NONE</attr>'
           '<attr key="originalOutputName" type="string">events</attr>'
           '<attr key="typeIdentifier" type="string">EVTS</attr>'
           '<node name="info" path="/mainloop/Recorder/outInfo/0/info/">'
           f'<attr key="sizeX" type="int">{width}</attr><attr key="sizeY" type="int">{height}</attr>'
           '<attr key="source" type="string">ebvs_cert</attr></node></node></node></dv>').encode()
    # root offset, "IOHE", vtable (size 10, table 20, fields at 4, 8, 16), table at 24:
    # soffset to the vtable, compression (int32 NONE), file_data_position (int64 -1), string offset
    head = struct.pack("<I4sHHHHH6xiiqI", 24, b"IOHE", 10, 20, 4, 8, 16, 16, 0, -1, 4)
    body = struct.pack("<I", len(xml)) + xml + b"\0"
    return head + body + b"\0" * (-len(body) % 4)


def _aedat4_event_packet(events: np.ndarray) -> bytes:
    """A size-prefixed EventPacket flatbuffer ("EVTS"): structs {t int64, x int16, y int16,
    on bool} of 16 bytes, the vector 8-aligned within the packet."""
    el = np.zeros(len(events), np.dtype([("t", "<i8"), ("x", "<i2"), ("y", "<i2"), ("on", "u1"), ("pad", "V3")]))
    el["t"], el["x"], el["y"], el["on"] = events["t"], events["x"], events["y"], events["p"] > 0
    # root offset (table at 20), "EVTS", vtable (size 6, table 8, field at 4), table: soffset 8,
    # vector offset (vector at 28: length, then the elements at 32)
    rest = struct.pack("<I4sHHH2xiII", 16, b"EVTS", 6, 8, 4, 8, 4, len(el)) + el.tobytes()
    return struct.pack("<I", len(rest)) + rest


def write_aedat4(path: str | os.PathLike[str], events: np.ndarray, width: int = 1280, height: int = 720,
                 packet_events: int = 4096) -> int:
    """Write events to an uncompressed AEDAT 4 file (one polarity stream).

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    events : numpy.ndarray
        Events (fields t [us], x, y, p).
    width, height : int
        Sensor size [px]; events must lie inside it.
    packet_events : int
        Events per packet.

    Returns
    -------
    int
        Bytes written.
    """
    if len(events) and (int(events["x"].max()) >= width or int(events["y"].max()) >= height):
        raise EventFormatError(f"events outside the {width}x{height} sensor")
    hdr = _aedat4_ioheader(width, height)
    with open(path, "wb") as fh:
        n = fh.write(AEDAT4_MAGIC + struct.pack("<I", len(hdr)) + hdr)
        for i in range(0, len(events), packet_events):
            pkt = _aedat4_event_packet(events[i:i + packet_events])
            n += fh.write(struct.pack("<II", 0, len(pkt)) + pkt)
    return n



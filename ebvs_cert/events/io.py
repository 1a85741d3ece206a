"""Writing events as Prophesee RAW EVT 3.0 (the format an EVK4 records by default).

EVT 3.0 is a stream of little-endian 16-bit words, the type in the top 4 bits:
EVT_ADDR_Y (0x0, y in 11 bits), EVT_ADDR_X (0x2, x in 11 bits, polarity in bit
11: 1 = ON), EVT_TIME_LOW (0x6, the 12 low bits of the 24-bit us timestamp) and
EVT_TIME_HIGH (0x8, its 12 high bits). The writer emits TIME_HIGH when the high
part changes, TIME_LOW when the low part changes, ADDR_Y when the row changes,
then one ADDR_X per event (no vectors), after an ASCII header ``% key value``
ended by ``% end``. Timestamps wrap every 2^24 us, as a camera's do; readers
unwrap them (TIME_HIGH dropping by at least 2^11).
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from ..events.types import EVENT_DTYPE
from ..exceptions import EventFormatError

__all__ = ["write_evt3", "encode_evt3", "write_aedat4", "read_header", "RawHeader",
           "RawReader", "Aedat4Reader", "StreamStats", "decode_words", "detect_format", "open_events",
           "event_info", "SENSOR_SIZES"]


def encode_evt3(events: np.ndarray) -> np.ndarray:
    """The EVT 3.0 words (uint16) of time-sorted events (fields t [us], x, y, p)."""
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
        (new_th, (0x8 << 12) | th),
        (new_tl, (0x6 << 12) | tl),
        (new_y, (0x0 << 12) | (y & 0x7FF)),
    ):
        out[pos[mask]] = word[mask]
        pos += mask
    out[pos] = (0x2 << 12) | ((p > 0).astype(np.int64) << 11) | (x & 0x7FF)
    return out


def write_evt3(path: str | Path, events: np.ndarray, width: int = 1280, height: int = 720) -> int:
    """Write events to an EVT 3.0 RAW file; returns the number of bytes written."""
    words = encode_evt3(events)
    header = (
        "% evt 3.0\n"
        f"% format EVT3;height={height};width={width}\n"
        f"% geometry {width}x{height}\n"
        "% generator ebvs_cert simulator\n"
        "% end\n"
    ).encode()
    data = header + words.astype("<u2").tobytes()
    Path(path).write_bytes(data)
    return len(data)


# ====================================================================== reading



#: Sensor size by the plugin or sensor name found in RAW headers without a geometry line.
SENSOR_SIZES = {
    "gen3": (640, 480), "gen31": (640, 480), "gen4": (1280, 720), "gen41": (1280, 720),
    "imx636": (1280, 720), "imx646": (1280, 720), "genx320": (320, 320), "imx8": (640, 480),
}
CHUNK_BYTES = 1 << 20
_HEADER_LIMIT = 1 << 16


@dataclass
class RawHeader:
    """ASCII header of a Prophesee RAW / DAT file."""

    fields: dict[str, str]
    size: int
    format: str | None
    width: int | None
    height: int | None
    lines: list[str] = field(default_factory=list)


def read_header(fh) -> RawHeader:
    """Parse ``% key value`` lines up to ``% end`` or the first line not starting with ``%``."""
    fh.seek(0)
    fields: dict[str, str] = {}
    lines = []
    size = 0
    while True:
        pos = fh.tell()
        first = fh.read(1)
        if first != b"%":
            fh.seek(pos)
            size = pos
            break
        line = fh.readline(4096)
        if not line.endswith(b"\n"):
            raise EventFormatError("header line without newline: truncated or not a RAW file")
        text = line.decode("ascii", errors="replace").strip()
        lines.append(text)
        if fh.tell() > _HEADER_LIMIT:
            raise EventFormatError("header longer than 64 KiB: not an event file")
        if text == "end":
            size = fh.tell()
            break
        key, _, value = text.partition(" ")
        fields[key.strip()] = value.strip()
    fmt = None
    evt = fields.get("evt", "")
    fstr = fields.get("format", "")
    if evt.startswith("3") or fstr.upper().startswith("EVT3"):
        fmt = "evt3"
    elif evt.startswith("2.1") or fstr.upper().startswith("EVT21"):
        fmt = "evt21"
    elif evt.startswith("2") or fstr.upper().startswith("EVT2"):
        fmt = "evt2"
    width = height = None
    for part in fstr.split(";")[1:]:
        k, _, v = part.partition("=")
        if k == "width":
            width = int(v)
        elif k == "height":
            height = int(v)
    if width is None and "geometry" in fields:
        try:
            width, height = (int(v) for v in fields["geometry"].lower().split("x"))
        except ValueError as exc:
            raise EventFormatError(f"bad geometry line {fields['geometry']!r}") from exc
    if width is None:
        blob = " ".join(fields.values()).lower()
        for name, wh in sorted(SENSOR_SIZES.items(), key=lambda kv: -len(kv[0])):
            if f"_{name}_" in f"_{blob.replace(' ', '_')}_" or f"plugin_{name}" in blob.replace(" ", "_"):
                width, height = wh
                break
    return RawHeader(fields, size, fmt, width, height, lines)


# --- numba decoders: state carried across chunks, corrupt words counted ---------------
# EVT 3.0 state: [t_high, t_low, y, base_x, pol, loops, have_time, corrupt]
@numba.njit(cache=True)
def _evt3_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    n = 0
    th, tl, y, bx, pol, loops, have, bad = st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7]
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 12
        if typ == 0x8:  # EVT_TIME_HIGH
            nth = w & 0xFFF
            if have and nth < th and th - nth >= (1 << 11):
                loops += 1
            th = nth
            have = 1
        elif typ == 0x6:  # EVT_TIME_LOW
            tl = w & 0xFFF
        elif typ == 0x0:  # EVT_ADDR_Y
            y = w & 0x7FF
        elif typ == 0x2:  # EVT_ADDR_X
            x = w & 0x7FF
            if have and x < width and y < height:
                out_t[n] = (loops << 24) | (th << 12) | tl
                out_x[n], out_y[n], out_p[n] = x, y, (w >> 11) & 1
                n += 1
            else:
                bad += 1
        elif typ == 0x3:  # VECT_BASE_X
            bx = w & 0x7FF
            pol = (w >> 11) & 1
        elif typ == 0x4 or typ == 0x5:  # VECT_12 / VECT_8
            nb = 12 if typ == 0x4 else 8
            m = w & (0xFFF if nb == 12 else 0xFF)
            t = (loops << 24) | (th << 12) | tl
            for b in range(nb):
                if (m >> b) & 1:
                    x = bx + b
                    if have and x < width and y < height:
                        out_t[n] = t
                        out_x[n], out_y[n], out_p[n] = x, y, pol
                        n += 1
                    else:
                        bad += 1
            bx += nb
        elif typ == 0xA or typ == 0xE or typ == 0x7 or typ == 0xF:
            pass  # trigger, others, continued: not CD events
        else:
            bad += 1
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = th, tl, y, bx, pol, loops, have, bad
    return n


# EVT 2.0 state: [t_high, have_time, corrupt]
@numba.njit(cache=True)
def _evt2_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    n = 0
    th, have, bad = st[0], st[1], st[2]
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 28
        if typ == 0x8:
            th = w & 0xFFFFFFF
            have = 1
        elif typ == 0x0 or typ == 0x1:
            x = (w >> 11) & 0x7FF
            y = w & 0x7FF
            if have and x < width and y < height:
                out_t[n] = (th << 6) | ((w >> 22) & 0x3F)
                out_x[n], out_y[n], out_p[n] = x, y, typ
                n += 1
            else:
                bad += 1
        elif typ == 0xA or typ == 0xE or typ == 0xF:
            pass
        else:
            bad += 1
    st[0], st[1], st[2] = th, have, bad
    return n


# EVT 2.1 state: [t_high, have_time, corrupt]; words are 64-bit
@numba.njit(cache=True)
def _evt21_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    n = 0
    th, have, bad = st[0], st[1], st[2]
    for i in range(words.shape[0]):
        w = words[i]
        typ = np.int64(w >> np.uint64(60))
        if typ == 0x8:
            th = np.int64((w >> np.uint64(32)) & np.uint64(0xFFFFFFF))
            have = 1
        elif typ == 0x0 or typ == 0x1:
            ts = np.int64((w >> np.uint64(54)) & np.uint64(0x3F))
            x0 = np.int64((w >> np.uint64(43)) & np.uint64(0x7FF))
            y = np.int64((w >> np.uint64(32)) & np.uint64(0x7FF))
            m = np.int64(w & np.uint64(0xFFFFFFFF))
            for b in range(32):
                if (m >> b) & 1:
                    x = x0 + b
                    if have and x < width and y < height:
                        out_t[n] = (th << 6) | ts
                        out_x[n], out_y[n], out_p[n] = x, y, typ
                        n += 1
                    else:
                        bad += 1
        elif typ == 0xA or typ == 0xE or typ == 0xF:
            pass
        else:
            bad += 1
    st[0], st[1], st[2] = th, have, bad
    return n


_DECODERS = {"evt3": (_evt3_decode, "<u2", 12, 8), "evt2": (_evt2_decode, "<u4", 1, 3),
             "evt21": (_evt21_decode, "<u8", 32, 3)}


@dataclass
class StreamStats:
    """What a reader saw: events, corrupt words, trailing bytes."""

    events: int = 0
    corrupt: int = 0
    trailing_bytes: int = 0


class RawReader:
    """Streaming reader of Prophesee RAW EVT 3.0 / 2.0 / 2.1 files in bounded memory."""

    def __init__(self, path: str | os.PathLike, chunk_bytes: int = CHUNK_BYTES,
                 width: int | None = None, height: int | None = None, evt21_order: str = "imx636"):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise EventFormatError(f"no such file: {self.path}")
        with open(self.path, "rb") as fh:
            self.header = read_header(fh)
        if self.header.format is None:
            raise EventFormatError(
                f"{self.path}: unknown or missing format in the header (expected '% evt 3.0', "
                "'% evt 2.0', '% evt 2.1' or '% format EVT3;...'); give the format explicitly"
            )
        self.format = self.header.format
        self.width = width or self.header.width
        self.height = height or self.header.height
        if not self.width or not self.height:
            raise EventFormatError(f"{self.path}: sensor size unknown; pass width and height")
        if evt21_order not in ("imx636", "le64"):
            raise EventFormatError("evt21_order must be 'imx636' or 'le64'")
        self.evt21_order = evt21_order
        self.chunk_bytes = max(1024, int(chunk_bytes))
        self.stats = StreamStats()

    def word_chunks(self) -> Iterator[np.ndarray]:
        dec, dtype, _, _ = _DECODERS[self.format]
        size = np.dtype(dtype).itemsize
        with open(self.path, "rb") as fh:
            fh.seek(self.header.size)
            step = self.chunk_bytes - self.chunk_bytes % size
            rest = b""
            while True:
                buf = fh.read(step)
                self.last_read_ns = time.perf_counter_ns()  # latency reference of the runtime
                if not buf:
                    break
                buf = rest + buf
                k = len(buf) - len(buf) % size
                rest = buf[k:]
                w = np.frombuffer(buf[:k], dtype=dtype)
                if self.format == "evt21" and self.evt21_order == "imx636":
                    halves = w.view("<u4").reshape(-1, 2).astype(np.uint64)
                    w = (halves[:, 0] << np.uint64(32)) | halves[:, 1]
                yield w
            self.stats.trailing_bytes = len(rest)

    def __iter__(self) -> Iterator[np.ndarray]:
        """Chunks of events (structured arrays, fields t [us], x, y, p)."""
        st = np.zeros(_DECODERS[self.format][3], dtype=np.int64)
        self.stats = StreamStats()
        bufs = None  # decoder output, allocated once per stream (not per chunk)
        for w in self.word_chunks():
            ev, bufs = decode_words(self.format, w, st, self.width, self.height, bufs)
            self.stats.events += len(ev)
            yield ev
        self.stats.corrupt = int(st[-1])


def decode_words(fmt: str, words: np.ndarray, st: np.ndarray, width: int, height: int, bufs=None):
    """Decode one chunk of RAW words with the state ``st`` carried across chunks.

    Returns the events (structured array) and the output buffers, to be passed back so that
    they are allocated once per stream, not once per chunk.
    """
    dec, _, per_word, _ = _DECODERS[fmt]
    cap = len(words) * per_word
    if bufs is None or bufs[0].shape[0] < cap:
        bufs = tuple(np.empty(cap, np.int64) for _ in range(4))
    t, x, y, p = bufs
    n = dec(words, st, width, height, t, x, y, p)
    ev = np.empty(n, EVENT_DTYPE)
    ev["t"], ev["x"], ev["y"] = t[:n], x[:n], y[:n]
    ev["p"] = np.where(p[:n] > 0, 1, -1)
    return ev, bufs


# --- other formats ------------------------------------------------------------
def _read_dat(path: str, chunk_events: int = 1 << 20) -> Iterator[np.ndarray]:
    with open(path, "rb") as fh:
        hdr = read_header(fh)
        fh.seek(hdr.size)
        ev_type, ev_size = fh.read(2) if hdr.size else (None, None)
        if ev_size != 8:
            raise EventFormatError(f"{path}: DAT event size {ev_size}, expected 8")
        while True:
            raw = np.fromfile(fh, dtype="<u4", count=2 * chunk_events)
            if raw.size == 0:
                break
            raw = raw[: raw.size - raw.size % 2].reshape(-1, 2)
            ev = np.empty(len(raw), EVENT_DTYPE)
            ev["t"] = raw[:, 0]
            ev["x"] = raw[:, 1] & 0x3FFF
            ev["y"] = (raw[:, 1] >> 14) & 0x3FFF
            ev["p"] = np.where((raw[:, 1] >> 28) & 0xF, 1, -1)
            yield ev


def _from_columns(cols: dict[str, np.ndarray]) -> np.ndarray:
    missing = {"t", "x", "y", "p"} - set(cols)
    if missing:
        raise EventFormatError(f"missing event fields {sorted(missing)} (need t, x, y, p)")
    n = len(cols["t"])
    if any(len(cols[k]) != n for k in "xyp"):
        raise EventFormatError("event fields of different lengths")
    ev = np.empty(n, EVENT_DTYPE)
    ev["t"] = np.asarray(cols["t"], dtype=np.int64)
    ev["x"], ev["y"] = cols["x"], cols["y"]
    ev["p"] = np.where(np.asarray(cols["p"]) > 0, 1, -1)
    return ev


def _read_csv(path: str, chunk_lines: int = 1 << 20) -> Iterator[np.ndarray]:
    with open(path) as fh:
        first = fh.readline()
        names = [c.strip().lower() for c in first.replace(";", ",").split(",")]
        has_header = not all(_is_number(c) for c in names)
        if has_header:
            alias = {"timestamp": "t", "ts": "t", "polarity": "p", "pol": "p"}
            names = [alias.get(c, c) for c in names]
        else:
            fh.seek(0)
            names = None
        while True:
            block = [ln for _, ln in zip(range(chunk_lines), fh)]
            if not block:
                break
            try:
                arr = np.loadtxt(block, delimiter=",", ndmin=2, dtype=np.int64)
            except ValueError as exc:
                raise EventFormatError(f"{path}: not a numeric event CSV: {exc}") from exc
            if arr.shape[1] != 4:
                raise EventFormatError(f"{path}: expected 4 columns, got {arr.shape[1]}")
            if names is None:  # no header: x, y, p, t unless the first column looks like time
                first_is_t = arr[:, 0].max() > 2048 or np.any(arr[:, 2] > 1)
                names = ["t", "x", "y", "p"] if first_is_t else ["x", "y", "p", "t"]
            yield _from_columns({n: arr[:, i] for i, n in enumerate(names)})


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _read_numpy(path: str) -> Iterator[np.ndarray]:
    obj = np.load(path, allow_pickle=False)
    if isinstance(obj, np.ndarray):
        if obj.dtype.names is None:
            raise EventFormatError(f"{path}: a .npy event file must hold a structured array (t, x, y, p)")
        yield _from_columns({n: obj[n] for n in obj.dtype.names})
    else:
        with obj:
            if "events" in obj.files and obj["events"].dtype.names:
                e = obj["events"]
                yield _from_columns({n: e[n] for n in e.dtype.names})
            else:
                yield _from_columns({k: obj[k] for k in obj.files})


def _read_hdf5(path: str, chunk: int = 1 << 20) -> Iterator[np.ndarray]:
    try:
        import h5py
    except ImportError as exc:
        raise EventFormatError("reading HDF5 needs h5py: pip install 'ebvs_cert[hdf5]'") from exc
    with h5py.File(path, "r") as f:
        g = f["events"] if "events" in f else f
        names = {k: k for k in g.keys()}
        for alias, k in (("timestamp", "t"), ("ts", "t"), ("polarity", "p")):
            if alias in names:
                names[k] = alias
        missing = {"t", "x", "y", "p"} - set(names)
        if missing:
            raise EventFormatError(f"{path}: HDF5 needs datasets t, x, y, p (missing {sorted(missing)})")
        n = g[names["t"]].shape[0]
        for i in range(0, n, chunk):
            yield _from_columns({k: g[names[k]][i:i + chunk] for k in "txyp"})


# ------------------------------------------------------------------------------ AEDAT 4
AEDAT4_MAGIC = b"#!AER-DAT4.0\r\n"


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


def write_aedat4(path: str | Path, events: np.ndarray, width: int = 1280, height: int = 720,
                 packet_events: int = 4096) -> int:
    """Write events to an uncompressed AEDAT 4 file (one polarity stream); returns its size."""
    if len(events) and (int(events["x"].max()) >= width or int(events["y"].max()) >= height):
        raise EventFormatError(f"events outside the {width}x{height} sensor")
    hdr = _aedat4_ioheader(width, height)
    with open(path, "wb") as fh:
        n = fh.write(AEDAT4_MAGIC + struct.pack("<I", len(hdr)) + hdr)
        for i in range(0, len(events), packet_events):
            pkt = _aedat4_event_packet(events[i:i + packet_events])
            n += fh.write(struct.pack("<II", 0, len(pkt)) + pkt)
    return n


class Aedat4Reader:
    """AEDAT 4 (iniVation DV) files through the ``aedat`` package (extra ``aedat``): packet by
    packet, so memory stays bounded; events of the first polarity stream."""

    format = "aedat4"

    def __init__(self, path: str | os.PathLike, width: int | None = None, height: int | None = None):
        try:
            import aedat
        except ImportError as exc:
            raise EventFormatError("reading AEDAT 4 needs the aedat package: pip install 'ebvs_cert[aedat]'") from exc
        self.path = os.fspath(path)
        try:
            self._decoder = aedat.Decoder(self.path)
            streams = self._decoder.id_to_stream()
        except Exception as exc:  # the decoder's own parse errors
            raise EventFormatError(f"{self.path}: not a readable AEDAT 4 file: {exc}") from exc
        ids = sorted(k for k, v in streams.items() if v.get("type") == "events")
        if not ids:
            raise EventFormatError(f"{self.path}: AEDAT 4 file without an event stream")
        self.stream_id = ids[0]
        info = streams[self.stream_id]
        self.width = width or info.get("width") or None
        self.height = height or info.get("height") or None
        self.stats = StreamStats()

    def __iter__(self) -> Iterator[np.ndarray]:
        import aedat

        self.stats = StreamStats()
        dec = self._decoder if self._decoder is not None else aedat.Decoder(self.path)
        self._decoder = None  # a decoder is read once; a second pass opens the file again
        while True:
            try:
                packet = next(dec)
            except StopIteration:
                return
            except Exception as exc:
                raise EventFormatError(f"{self.path}: corrupt AEDAT 4 packet: {exc}") from exc
            if packet.get("stream_id") != self.stream_id or "events" not in packet:
                continue
            e = packet["events"]
            ev = np.empty(len(e), EVENT_DTYPE)
            ev["t"], ev["x"], ev["y"] = e["t"], e["x"], e["y"]
            ev["p"] = np.where(e["on"], 1, -1)
            self.stats.events += len(ev)
            yield ev


def detect_format(path: str | os.PathLike) -> str:
    """'evt3', 'evt2', 'evt21', 'dat', 'csv', 'npy', 'npz', 'hdf5' or 'aedat4' from the content
    (header first)."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise EventFormatError(f"no such file: {p}")
    with open(p, "rb") as fh:
        head = fh.read(len(AEDAT4_MAGIC))
        if head == AEDAT4_MAGIC:
            return "aedat4"
        if head.startswith(b"\x89HDF"):
            return "hdf5"
        if head.startswith(b"\x93NUMPY"):
            return "npy"
        if head.startswith(b"PK"):
            return "npz"
        if head.startswith(b"%"):
            hdr = read_header(fh)
            if hdr.format:
                return hdr.format
            if p.lower().endswith(".dat") or "Data file containing" in " ".join(hdr.lines):
                return "dat"
            raise EventFormatError(f"{p}: header names no known event format")
    if p.lower().endswith((".csv", ".txt")):
        return "csv"
    raise EventFormatError(
        f"{p}: unknown event format (no RAW/DAT header, not HDF5/NPY/NPZ, not .csv); "
        "supported: EVT 3.0, EVT 2.0, EVT 2.1, DAT, CSV, HDF5, NPY, NPZ, AEDAT 4"
    )


def open_events(path: str | os.PathLike, chunk_bytes: int = CHUNK_BYTES, **kw):
    """An iterable of event chunks with ``.format``, ``.width``, ``.height`` and ``.stats``."""
    fmt = detect_format(path)
    if fmt in ("evt3", "evt2", "evt21"):
        return RawReader(path, chunk_bytes=chunk_bytes, **kw)
    if fmt == "aedat4":
        return Aedat4Reader(path, **{k: v for k, v in kw.items() if k in ("width", "height")})
    return _GenericReader(os.fspath(path), fmt, **kw)


class _GenericReader:
    def __init__(self, path: str, fmt: str, width: int | None = None, height: int | None = None):
        self.path, self.format = path, fmt
        self.width, self.height = width, height
        self.stats = StreamStats()

    def __iter__(self):
        gen = {"dat": _read_dat, "csv": _read_csv, "npy": _read_numpy, "npz": _read_numpy,
               "hdf5": _read_hdf5}[self.format](self.path)
        self.stats = StreamStats()
        for ev in gen:
            self.stats.events += len(ev)
            yield ev


def event_info(path: str | os.PathLike) -> dict:
    """Format, sensor size, counts and time span of an event file (streamed)."""
    r = open_events(path)
    n = pos = 0
    t_first = t_last = None
    xmax = ymax = 0
    for ev in r:
        if not len(ev):
            continue
        n += len(ev)
        pos += int((ev["p"] > 0).sum())
        t_first = int(ev["t"][0]) if t_first is None else t_first
        t_last = int(ev["t"][-1])
        xmax, ymax = max(xmax, int(ev["x"].max())), max(ymax, int(ev["y"].max()))
    width = r.width or (xmax + 1 if n else None)
    height = r.height or (ymax + 1 if n else None)
    return {"format": r.format, "width": width, "height": height, "events": n, "positive": pos,
            "negative": n - pos, "t_first_us": t_first, "t_last_us": t_last,
            "corrupt_words": r.stats.corrupt, "trailing_bytes": r.stats.trailing_bytes}

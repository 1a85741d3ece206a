"""Reading event files in bounded memory: RAW EVT 3.0 / 2.0 / 2.1, DAT, CSV, NPY / NPZ, HDF5, AEDAT 4.

Every reader is an iterable of event chunks (structured arrays of
:data:`~ebvs_cert.events.types.EVENT_DTYPE`) with ``.format``, ``.width``, ``.height`` and
``.stats`` (:class:`StreamStats`: events, corrupt words, trailing bytes, and the warnings they
call for). :func:`open_events` picks the reader from the file's content.

Examples
--------
>>> import numpy as np, tempfile, os
>>> from ebvs_cert.events.writers import write_evt3
>>> ev = np.zeros(3, EVENT_DTYPE); ev["t"] = [5, 6, 7]; ev["x"] = 9; ev["p"] = 1
>>> path = os.path.join(tempfile.mkdtemp(), "e.raw")
>>> _ = write_evt3(path, ev)
>>> info = event_info(path)
>>> info["format"], info["events"], info["t_last_us"], info["warnings"]
('evt3', 3, 7, [])
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import EventFormatError
from .evt2 import N_STATE2, evt2_decode, evt21_decode
from .evt3 import N_STATE, evt3_decode
from .header import CHUNK_BYTES, detect_format, read_header
from .types import EVENT_DTYPE

__all__ = ["StreamStats", "RawReader", "Aedat4Reader", "GenericReader", "EventReader", "decode_words",
           "readonly_words", "open_events", "event_info"]

# format: (decoder, word dtype, events per word at most, state size)
_DECODERS: dict[str, tuple[Callable[..., int], str, int, int]] = {
    "evt3": (evt3_decode, "<u2", 12, N_STATE),
    "evt2": (evt2_decode, "<u4", 1, N_STATE2),
    "evt21": (evt21_decode, "<u8", 32, N_STATE2),
}


@dataclass
class StreamStats:
    """What a reader saw: events, corrupt words (and invalid events), trailing bytes."""

    events: int = 0
    corrupt: int = 0
    trailing_bytes: int = 0

    def warnings(self) -> tuple[str, ...]:
        """What the stream's defects mean for a user, one sentence each.

        Returns
        -------
        tuple of str
            Empty for a clean stream.
        """
        out = []
        if self.trailing_bytes:
            s = "" if self.trailing_bytes == 1 else "s"
            out.append(f"file ends inside a word: {self.trailing_bytes} trailing byte{s} ignored "
                       "(truncated recording?)")
        if self.corrupt:
            s = "" if self.corrupt == 1 else "s"
            out.append(f"{self.corrupt} corrupt word{s} skipped (unknown word type, event before the "
                       "first time word, or address outside the sensor)")
        return tuple(out)


class RawReader:
    """Streaming reader of Prophesee RAW EVT 3.0 / 2.0 / 2.1 files in bounded memory.

    Parameters
    ----------
    path : str or os.PathLike
        The RAW file.
    chunk_bytes : int
        Bytes read at a time.
    width, height : int, optional
        Sensor size [px], when the header does not give it.
    evt21_order : str
        Word order of EVT 2.1: 'imx636' (two 32-bit halves, high first, as the IMX636
        writes them) or 'le64'.
    """

    def __init__(self, path: str | os.PathLike[str], chunk_bytes: int = CHUNK_BYTES,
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
        self.format: str = self.header.format
        w, h = width or self.header.width, height or self.header.height
        if not w or not h:
            raise EventFormatError(f"{self.path}: sensor size unknown; pass width and height")
        self.width: int = w
        self.height: int = h
        if evt21_order not in ("imx636", "le64"):
            raise EventFormatError("evt21_order must be 'imx636' or 'le64'")
        self.evt21_order = evt21_order
        self.chunk_bytes = max(1024, int(chunk_bytes))
        self.stats = StreamStats()
        self.last_read_ns = 0

    def word_chunks(self) -> Iterator[np.ndarray]:
        """The file's words, chunk by chunk (``stats.trailing_bytes`` set at the end).

        Yields
        ------
        numpy.ndarray
            uint16 (EVT 3.0), uint32 (EVT 2.0) or uint64 (EVT 2.1) words.
        """
        dtype = _DECODERS[self.format][1]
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


def readonly_words(words: np.ndarray, dtype: Any) -> np.ndarray:
    """``words`` as read-only C-contiguous words of ``dtype``, as the file readers pass them.

    The compiled kernels then have one specialisation each (a writable, strided or other-typed
    array would compile, and cache, a second one). Words already in that form are returned as
    they are; others are converted (a copy only when the layout or type differs).

    Parameters
    ----------
    words : numpy.ndarray
        RAW words.
    dtype : numpy dtype or str
        The format's word type (``uint16`` for EVT 3.0, ``uint32`` for EVT 2.x).

    Returns
    -------
    numpy.ndarray
        Read-only, C-contiguous, of ``dtype``.

    Examples
    --------
    >>> w = readonly_words(np.arange(4), np.uint16)
    >>> w.dtype.name, w.flags.writeable, readonly_words(w, np.uint16) is w
    ('uint16', False, True)
    """
    if words.flags.writeable or not words.flags.c_contiguous or words.dtype != np.dtype(dtype):
        words = np.ascontiguousarray(words, dtype).view()
        words.flags.writeable = False
    return words


def decode_words(fmt: str, words: np.ndarray, st: np.ndarray, width: int, height: int,
                 bufs: tuple[np.ndarray, ...] | None = None) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Decode one chunk of RAW words with the state ``st`` carried across chunks.

    Parameters
    ----------
    fmt : str
        'evt3', 'evt2' or 'evt21'.
    words : numpy.ndarray
        The chunk's words (:meth:`RawReader.word_chunks`).
    st : numpy.ndarray
        int64 decoder state (updated; zeros at the stream's start; its last field counts
        corrupt words).
    width, height : int
        Sensor size [px].
    bufs : tuple of numpy.ndarray, optional
        Output buffers returned by the previous call.

    Returns
    -------
    events : numpy.ndarray
        Structured array of :data:`~ebvs_cert.events.types.EVENT_DTYPE`.
    bufs : tuple of numpy.ndarray
        The output buffers, to pass back so that they are allocated once per stream.
    """
    dec, dtype, per_word, _ = _DECODERS[fmt]
    words = readonly_words(words, dtype)  # one compiled decoder per format
    cap = len(words) * per_word
    if bufs is None or bufs[0].shape[0] < cap:
        bufs = tuple(np.empty(cap, np.int64) for _ in range(4))
    t, x, y, p = bufs
    n = dec(words, st, width, height, t, x, y, p)
    ev = np.empty(n, EVENT_DTYPE)
    ev["t"], ev["x"], ev["y"] = t[:n], x[:n], y[:n]
    ev["p"] = np.where(p[:n] > 0, 1, -1)
    return ev, bufs


# ------------------------------------------------------------------------ other formats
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


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _read_csv(path: str, chunk_lines: int = 1 << 20) -> Iterator[np.ndarray]:
    with open(path) as fh:
        first = fh.readline()
        head = [c.strip().lower() for c in first.replace(";", ",").split(",")]
        names: list[str] | None = None
        if not all(_is_number(c) for c in head):
            alias = {"timestamp": "t", "ts": "t", "polarity": "p", "pol": "p"}
            names = [alias.get(c, c) for c in head]
        else:
            fh.seek(0)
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


class Aedat4Reader:
    """AEDAT 4 (iniVation DV) files through the ``aedat`` package (extra ``aedat``).

    Packet by packet, so memory stays bounded; events of the first polarity stream.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    width, height : int, optional
        Sensor size [px], when the file does not give it.
    """

    format = "aedat4"

    def __init__(self, path: str | os.PathLike[str], width: int | None = None, height: int | None = None):
        try:
            import aedat
        except ImportError as exc:
            raise EventFormatError("reading AEDAT 4 needs the aedat package: pip install 'ebvs_cert[aedat]'") from exc
        self.path = os.fspath(path)
        try:
            self._decoder: Any = aedat.Decoder(self.path)
            streams = self._decoder.id_to_stream()
        except Exception as exc:  # the decoder's own parse errors
            raise EventFormatError(f"{self.path}: not a readable AEDAT 4 file: {exc}") from exc
        ids = sorted(k for k, v in streams.items() if v.get("type") == "events")
        if not ids:
            raise EventFormatError(f"{self.path}: AEDAT 4 file without an event stream")
        self.stream_id = ids[0]
        info = streams[self.stream_id]
        self.width: int | None = width or info.get("width") or None
        self.height: int | None = height or info.get("height") or None
        self.stats = StreamStats()

    def __iter__(self) -> Iterator[np.ndarray]:
        """Chunks of events (one per packet)."""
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


class GenericReader:
    """DAT, CSV, NPY / NPZ and HDF5 files as event chunks.

    Parameters
    ----------
    path : str
        The file.
    fmt : str
        'dat', 'csv', 'npy', 'npz' or 'hdf5'.
    width, height : int, optional
        Sensor size [px] (these formats do not carry it).
    """

    def __init__(self, path: str, fmt: str, width: int | None = None, height: int | None = None):
        self.path, self.format = path, fmt
        self.width, self.height = width, height
        self.stats = StreamStats()

    def __iter__(self) -> Iterator[np.ndarray]:
        """Chunks of events."""
        gen = {"dat": _read_dat, "csv": _read_csv, "npy": _read_numpy, "npz": _read_numpy,
               "hdf5": _read_hdf5}[self.format](self.path)
        self.stats = StreamStats()
        for ev in gen:
            self.stats.events += len(ev)
            yield ev


#: Any of the readers :func:`open_events` returns.
EventReader = RawReader | Aedat4Reader | GenericReader


def open_events(path: str | os.PathLike[str], chunk_bytes: int = CHUNK_BYTES, **kw: Any) -> EventReader:
    """An iterable of event chunks with ``.format``, ``.width``, ``.height`` and ``.stats``.

    Parameters
    ----------
    path : str or os.PathLike
        The event file (format detected from its content).
    chunk_bytes : int
        Bytes read at a time (RAW files).
    **kw
        ``width``, ``height`` (and ``evt21_order`` for RAW files).

    Returns
    -------
    RawReader, Aedat4Reader or GenericReader
        The reader.
    """
    fmt = detect_format(path)
    if fmt in ("evt3", "evt2", "evt21"):
        return RawReader(path, chunk_bytes=chunk_bytes, **kw)
    if fmt == "aedat4":
        return Aedat4Reader(path, **{k: v for k, v in kw.items() if k in ("width", "height")})
    return GenericReader(os.fspath(path), fmt, **kw)


def event_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Format, sensor size, counts and time span of an event file (streamed).

    Parameters
    ----------
    path : str or os.PathLike
        The event file.

    Returns
    -------
    dict
        format, width, height, events, positive, negative, t_first_us, t_last_us,
        corrupt_words, trailing_bytes, and warnings (list of str: a truncated or corrupt
        recording).
    """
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
            "corrupt_words": r.stats.corrupt, "trailing_bytes": r.stats.trailing_bytes,
            "warnings": list(r.stats.warnings())}



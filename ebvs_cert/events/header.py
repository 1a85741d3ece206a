"""RAW / DAT file headers, format detection and sensor sizes.

Prophesee RAW and DAT files start with ASCII lines ``% key value``; the header ends with
``% end`` or at the first line not starting with ``%``. The format comes from ``% evt 3.0``
(or 2.0, 2.1) or ``% format EVT3;height=720;width=1280``, the sensor size from the format
line, a ``% geometry 1280x720`` line, or the plugin / sensor name (:data:`SENSOR_SIZES`).

Examples
--------
>>> import io
>>> h = read_header(io.BytesIO(b"% evt 3.0\\n% format EVT3;height=720;width=1280\\n% end\\n\\x00\\x80"))
>>> h.format, h.width, h.height, h.size
('evt3', 1280, 720, 52)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import BinaryIO

from ..exceptions import EventFormatError

__all__ = ["CHUNK_BYTES", "SENSOR_SIZES", "AEDAT4_MAGIC", "RawHeader", "read_header", "detect_format"]

#: Sensor size by the plugin or sensor name found in RAW headers without a geometry line.
SENSOR_SIZES = {
    "gen3": (640, 480), "gen31": (640, 480), "gen4": (1280, 720), "gen41": (1280, 720),
    "imx636": (1280, 720), "imx646": (1280, 720), "genx320": (320, 320), "imx8": (640, 480),
}
#: Bytes read at a time by the streaming readers.
CHUNK_BYTES = 1 << 20
#: First bytes of an AEDAT 4 file.
AEDAT4_MAGIC = b"#!AER-DAT4.0\r\n"
_HEADER_LIMIT = 1 << 16


@dataclass
class RawHeader:
    """ASCII header of a Prophesee RAW / DAT file: its fields, size [bytes], format, sensor size."""

    fields: dict[str, str]
    size: int
    format: str | None
    width: int | None
    height: int | None
    lines: list[str] = field(default_factory=list)


def _format_of(fields: dict[str, str]) -> str | None:
    evt = fields.get("evt", "")
    fstr = fields.get("format", "").upper()
    if evt.startswith("3") or fstr.startswith("EVT3"):
        return "evt3"
    if evt.startswith("2.1") or fstr.startswith("EVT21"):
        return "evt21"
    if evt.startswith("2") or fstr.startswith("EVT2"):
        return "evt2"
    return None


def _size_of(fields: dict[str, str]) -> tuple[int | None, int | None]:
    width = height = None
    for part in fields.get("format", "").split(";")[1:]:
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
    return width, height


def read_header(fh: BinaryIO) -> RawHeader:
    """Parse ``% key value`` lines up to ``% end`` or the first line not starting with ``%``.

    Parameters
    ----------
    fh : file object
        Binary file, read from its start (left at the end of the header).

    Returns
    -------
    RawHeader
        The fields, the header size and what they say of format and sensor.
    """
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
    width, height = _size_of(fields)
    return RawHeader(fields, size, _format_of(fields), width, height, lines)


def detect_format(path: str | os.PathLike[str]) -> str:
    """The format of an event file from its content (header first).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    str
        'evt3', 'evt2', 'evt21', 'dat', 'csv', 'npy', 'npz', 'hdf5' or 'aedat4'.
    """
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

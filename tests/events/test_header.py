"""RAW headers: format, sensor size from the format line, geometry or sensor name; detection."""

import io

import pytest

from ebvs_cert.events import SENSOR_SIZES, detect_format, read_header
from ebvs_cert.exceptions import EventFormatError


@pytest.mark.parametrize("text, fmt, size", [
    (b"% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n", "evt3", (1280, 720)),
    (b"% evt 2.0\n% geometry 640x480\n% end\n", "evt2", (640, 480)),
    (b"% evt 2.1\n% plugin_name hal_plugin_imx636_evk4\n% end\n", "evt21", (1280, 720)),
    (b"% format EVT21;height=320;width=320\n% end\n", "evt21", (320, 320)),
    (b"% Date 2020\n% plugin_name hal_plugin_gen3_fx3\n", None, (640, 480)),
])
def test_header_fields(text, fmt, size):
    h = read_header(io.BytesIO(text + b"\x00\x00"))
    assert (h.format, (h.width, h.height), h.size) == (fmt, size, len(text))


def test_bad_geometry():
    with pytest.raises(EventFormatError, match="geometry"):
        read_header(io.BytesIO(b"% evt 3.0\n% geometry axb\n% end\n"))


def test_sensor_sizes_known():
    assert SENSOR_SIZES["imx636"] == (1280, 720)


@pytest.mark.parametrize("name, content, fmt", [
    ("a.raw", b"% evt 3.0\n% end\n", "evt3"),
    ("a.npy", b"\x93NUMPY", "npy"),
    ("a.zip", b"PK\x03\x04", "npz"),
    ("a.h5", b"\x89HDF\r\n", "hdf5"),
    ("a.aedat4", b"#!AER-DAT4.0\r\n", "aedat4"),
    ("a.csv", b"t,x,y,p\n", "csv"),
    ("a.dat", b"% Data file containing CD events.\n", "dat"),
])
def test_detect_format(tmp_path, name, content, fmt):
    f = tmp_path / name
    f.write_bytes(content)
    assert detect_format(f) == fmt

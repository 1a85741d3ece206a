"""EVT 2.0 / 2.1 word rules: decoder and fused counter on hand-made words."""

import numpy as np

from ebvs_cert.events import KernelBox, count_file, decode_words

WORDS = [0x8000_0001, 0x1 << 28 | 5 << 22 | 7 << 11 | 3, 0x0 << 28 | 6 << 22 | 8 << 11 | 3,
         0xA000_0000, 0x3000_0000, 0x1 << 28 | 9 << 22 | 700 << 11 | 3]  # last: x beyond 640


def test_evt2_decode():
    st = np.zeros(3, np.int64)
    ev, _ = decode_words("evt2", np.array(WORDS, np.uint32), st, 640, 480)
    assert ev["t"].tolist() == [69, 70] and ev["x"].tolist() == [7, 8] and ev["p"].tolist() == [1, -1]
    assert st[2] == 2  # the unknown type and the event outside the sensor


def test_evt2_event_before_time_is_corrupt():
    st = np.zeros(3, np.int64)
    ev, _ = decode_words("evt2", np.array(WORDS[1:], np.uint32), st, 640, 480)
    assert len(ev) == 0 and st[2] == 4


def test_evt2_fused_counts(tmp_path):
    f = tmp_path / "e.raw"
    f.write_bytes(b"% evt 2.0\n% geometry 640x480\n% end\n" + np.array(WORDS, "<u4").tobytes())
    res = count_file(f, [KernelBox(0, 0, 640, 480)], 1)
    assert res.net[:, 0].tolist() == [1, -1] and res.corrupt == 2


def test_evt21_decode_mask():
    th = np.uint64(0x8) << np.uint64(60) | np.uint64(2) << np.uint64(32)
    cd = (np.uint64(1) << np.uint64(60) | np.uint64(3) << np.uint64(54) | np.uint64(10) << np.uint64(43)
          | np.uint64(4) << np.uint64(32) | np.uint64(0b101))
    st = np.zeros(3, np.int64)
    ev, _ = decode_words("evt21", np.array([th, cd], np.uint64), st, 640, 480)
    assert ev["x"].tolist() == [10, 12] and ev["t"].tolist() == [131, 131] and ev["y"].tolist() == [4, 4]

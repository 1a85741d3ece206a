"""Counting primitives: the counting state, one event, growing the counts."""

import numpy as np

from ebvs_cert.events.windows import (
    CS_BEFORE,
    CS_HAVE_T0,
    CS_IN,
    CS_OVERFLOW,
    CS_T0,
    count_event,
    count_state,
    grow,
)


def test_count_state():
    assert count_state(None)[CS_HAVE_T0] == 0
    cs = count_state(500)
    assert (cs[CS_T0], cs[CS_HAVE_T0]) == (500, 1)


def test_count_event_before_t0_and_overflow():
    lut = np.full((2, 2), 3, np.uint8)
    counts = np.zeros((2, 2), np.int64)
    cs = count_state(1000)
    count_event(999, 0, 0, 1, lut, 100, counts, cs, 2)
    count_event(1050, 0, 0, 0, lut, 100, counts, cs, 2)
    count_event(1250, 0, 0, 1, lut, 100, counts, cs, 2)  # window 2: beyond two rows
    assert cs[CS_BEFORE] == 1 and cs[CS_IN] == 1 and cs[CS_OVERFLOW] == 1
    assert counts.tolist() == [[-1, -1], [0, 0]]


def test_grow_keeps_rows():
    c = np.arange(6, dtype=np.int64).reshape(3, 2)
    g = grow(c, 10)
    assert g.shape == (11, 2) and (g[:3] == c).all() and not g[3:].any()
    assert grow(c, 1).shape == (6, 2)  # at least twice as many

"""Streaming counter: the same windows as counting the whole recording, on both paths."""

import numpy as np
import pytest

from ebvs_cert.events import count_arrays_numpy, encode_evt3, setup_kernels
from ebvs_cert.exceptions import EbvsError
from ebvs_cert.runtime.streaming import StreamingCounter

#: Words per chunk of the fused path's test (odd: chunks end anywhere in the stream).
WORDS_PER_CHUNK = 3001


def test_streaming_counter_matches_file_count(paper, recording):
    kernels = setup_kernels(paper)
    c = StreamingCounter(kernels, 5000)
    got = [net for _, net, _ in c.feed(recording.events[:100000])]
    got += [net for _, net, _ in c.feed(recording.events[100000:])]
    got.append(c.flush()[1])
    want, _ = count_arrays_numpy(recording.events, kernels, 5000)
    np.testing.assert_array_equal(np.array(got)[: len(want)], want)


def test_fused_words_equal_decoded_events_by_value(paper, recording):
    """feed_evt3_words on the encoded stream gives the windows of feed, index, counts and totals."""
    kernels = setup_kernels(paper)
    ev = recording.events[:300000]
    a = StreamingCounter(kernels, 5000)
    want = [(k, net.copy(), n) for k, net, n in a.feed(ev)] + [a.flush()]
    words = encode_evt3(ev)
    b = StreamingCounter(kernels, 5000)
    st = np.zeros(8, np.int64)
    got = []
    for i in range(0, len(words), WORDS_PER_CHUNK):
        got += [(k, net.copy(), n) for k, net, n in b.feed_evt3_words(words[i:i + WORDS_PER_CHUNK], st)]
    got.append(b.flush())
    assert b.events_decoded == len(ev) and b.t0 == a.t0 == int(ev["t"][0])
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_array_equal([g[1] for g in got], [w[1] for w in want])
    assert [g[2] for g in got] == [w[2] for w in want]
    assert sum(g[2] for g in got) == len(ev)


def test_stream_time_closes_windows_without_events(paper, recording):
    c = StreamingCounter(setup_kernels(paper), 5000)
    ev = recording.events[:1000]
    first = list(c.feed(ev))
    later = list(c.feed(ev[:0], now_us=int(ev["t"][-1]) + 20_000))
    assert len(later) >= 3 and [k for k, _, _ in later] == list(range(len(first), len(first) + len(later)))
    assert all(n == 0 for _, _, n in later[1:])


def test_bad_window(paper):
    with pytest.raises(EbvsError, match="positive"):
        StreamingCounter(setup_kernels(paper), 0)

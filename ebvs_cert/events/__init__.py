"""Event data: types, the EVT 3.0 core, EVT 2.x, readers and writers, counting in pixel kernels.

Modules: :mod:`~.types` (event dtype, kernel boxes), :mod:`~.evt3` (the EVT 3.0 word rules and
decoder), :mod:`~.evt2` (EVT 2.0 / 2.1), :mod:`~.header` (RAW headers, format detection),
:mod:`~.readers`, :mod:`~.writers`, :mod:`~.windows` (counting primitives), :mod:`~.fused` and
:mod:`~.evt3_table` (fused EVT 3.0 decode + count), :mod:`~.parallel` (the two-thread pass),
:mod:`~.counting` (the public counting API), :mod:`~.streaming` (chunk-by-chunk counting for
the runtime).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

#: name -> module of this package that defines it: the names load on first use, so that the
#: simulator (which needs the event dtype only) starts without the decoders' compiled kernels.
_LAZY = {
    **dict.fromkeys(("CountResult", "count_arrays", "count_arrays_numpy", "count_file"), "counting"),
    **dict.fromkeys(("SENSOR_SIZES", "detect_format", "read_header"), "header"),
    **dict.fromkeys(("RawReader", "StreamStats", "decode_words", "event_info", "open_events", "readonly_words"),
                    "readers"),
    **dict.fromkeys(("evt3_stream_count", "evt3_time_span", "stream_count"), "streaming"),
    **dict.fromkeys(("EVENT_DTYPE", "KernelBox", "kernel_lut", "setup_kernels"), "types"),
    **dict.fromkeys(("encode_evt3", "write_aedat4", "write_evt3"), "writers"),
}

__all__ = ["EVENT_DTYPE", "KernelBox", "kernel_lut", "setup_kernels", "count_file", "count_arrays",
           "count_arrays_numpy", "CountResult", "open_events", "event_info", "write_evt3", "encode_evt3",
           "decode_words", "readonly_words", "RawReader", "StreamStats", "write_aedat4", "stream_count", "evt3_stream_count",
           "evt3_time_span", "detect_format", "read_header", "SENSOR_SIZES"]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


if TYPE_CHECKING:  # pragma: no cover
    from .counting import CountResult, count_arrays, count_arrays_numpy, count_file  # noqa: F401
    from .header import SENSOR_SIZES, detect_format, read_header  # noqa: F401
    from .readers import (  # noqa: F401
        RawReader,
        StreamStats,
        decode_words,
        event_info,
        open_events,
        readonly_words,
    )
    from .streaming import evt3_stream_count, evt3_time_span, stream_count  # noqa: F401
    from .types import EVENT_DTYPE, KernelBox, kernel_lut, setup_kernels  # noqa: F401
    from .writers import encode_evt3, write_aedat4, write_evt3  # noqa: F401

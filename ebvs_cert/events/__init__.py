"""Event data: types, readers and writers of camera formats, net counting in pixel kernels."""

from .counting import CountResult, count_arrays, count_arrays_numpy, count_file
from .io import event_info, open_events, write_aedat4, write_evt3
from .types import EVENT_DTYPE, KernelBox, kernel_lut, setup_kernels

__all__ = ["CountResult", "count_arrays", "count_arrays_numpy", "count_file", "event_info", "open_events",
           "write_aedat4", "write_evt3", "EVENT_DTYPE", "KernelBox", "kernel_lut", "setup_kernels"]

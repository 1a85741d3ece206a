"""Kernel boxes and their look-up table."""

import numpy as np
import pytest

from ebvs_cert.events import EVENT_DTYPE, KernelBox, kernel_lut, setup_kernels
from ebvs_cert.exceptions import KernelError


def test_lut_bits_overlap():
    lut = kernel_lut([KernelBox(0, 0, 4, 4), KernelBox(2, 2, 4, 4)], 8, 8)
    assert lut[0, 0] == 1 and lut[3, 3] == 3 and lut[5, 5] == 2 and lut[7, 7] == 0
    assert lut.shape == (8, 8) and lut.dtype == np.uint8


@pytest.mark.parametrize("args, match", [((-1, 0, 2, 2), "negative"), ((0, 0, 0, 2), "at least"),
                                         ((0, 0, 1.5, 2), "integer")])
def test_bad_boxes(args, match):
    with pytest.raises(KernelError, match=match):
        KernelBox(*args)


def test_lut_refuses_off_sensor_and_too_many():
    with pytest.raises(KernelError, match="outside"):
        kernel_lut([KernelBox(6, 6, 4, 4)], 8, 8)
    with pytest.raises(KernelError, match="at most"):
        kernel_lut([KernelBox(0, 0, 1, 1)] * 9, 8, 8)
    with pytest.raises(KernelError, match="at least one"):
        kernel_lut([], 8, 8)


def test_setup_kernels_on_the_sensor(paper):
    k1, k2 = setup_kernels(paper)
    kernel_lut([k1, k2], paper.camera.width, paper.camera.height)


def test_event_dtype_fields():
    assert EVENT_DTYPE.names == ("t", "x", "y", "p")

"""The setup's parameter dataclasses: validation in __post_init__, kernels, Setup.replace."""

import dataclasses

import pytest

from ebvs_cert.exceptions import ConfigError, KernelError
from ebvs_cert.setup import Camera, Kernel, paper_setup, setup_from_dict

#: sum(w u) of a symmetric kernel is zero up to rounding
MOMENT_ABS = 1e-12


def test_kernel_larger_than_sensor():
    with pytest.raises(KernelError, match="does not fit"):
        Kernel(nu=2000, nv=10).pixel_box(Camera())
    with pytest.raises(KernelError):
        setup_from_dict({"kernel_q": {"nu": 1300}})


def test_kernel_weights_shape():
    with pytest.raises(KernelError, match="shape"):
        Kernel(nu=3, nv=2, weights=((1, 1, 1),))
    k = Kernel(nu=3, nv=1, weights=((1, 2, 3),))
    assert k.first_moment == pytest.approx(-1 * 1 + 0 * 2 + 1 * 3)
    assert not k.symmetric


def test_kernel_symmetric_and_offset():
    assert Kernel(nu=5, nv=3).symmetric
    assert abs(Kernel(nu=5, nv=3).first_moment) <= MOMENT_ABS
    k = Kernel(nu=4, nv=2, offset_u=10)
    assert k.first_moment == pytest.approx(4 * 2 * 10)


def test_replace_keeps_validation():
    with pytest.raises(ConfigError):
        dataclasses.replace(paper_setup().camera, fx=-1.0)


def test_setup_replace_sections():
    s = paper_setup().replace(control={"K": 2.5})
    assert s.control.K == 2.5 and s.orbit == paper_setup().orbit
    with pytest.raises(ConfigError, match="unknown section"):
        paper_setup().replace(nosuch={"a": 1})

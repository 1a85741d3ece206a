import dataclasses

import pytest

from ebvs_cert.exceptions import ConfigError, KernelError, ProfileError
from ebvs_cert.setup import Camera, Kernel, Pattern, load_setup, paper_setup, setup_from_dict


def test_preset_is_paper_setup(paper):
    assert paper.plant.p1_fwd == 2.530 and paper.plant.p2_bwd == 37.497
    assert paper.orbit.a == 0.18 and paper.orbit.period == pytest.approx(1.5)
    assert paper.control.K == 1.5
    assert paper.delta == pytest.approx(0.0486)


def test_toml_override(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[orbit]\na = 0.1\n[kernel_q]\nnu = 20\n[pattern_q]\nparams = {sigma = 430.0}\n')
    s = load_setup(f)
    assert s.orbit.a == 0.1 and s.kernel_q.nu == 20
    assert s.pattern_q.param_dict["sigma"] == 430.0
    assert s.plant == paper_setup().plant


@pytest.mark.parametrize(
    "text, match",
    [
        ("[orbit]\nb = 1\n", "unknown key"),
        ("[nosuch]\na = 1\n", "unknown section"),
        ("[orbit]\na = -1\n", "positive"),
        ("[orbit\n", "not valid TOML"),
        ("[camera]\nC = 0.0\n", "contrast threshold"),
    ],
)
def test_bad_config(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_setup(f)


def test_missing_config_file():
    with pytest.raises(ConfigError, match="does not exist"):
        load_setup("/nonexistent/setup.toml")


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
    k = Kernel(nu=4, nv=2, offset_u=10)
    assert k.first_moment == pytest.approx(4 * 2 * 10)


@pytest.mark.parametrize("expr", ["x*u", "u + t", "xdot*u**2"])
def test_profile_not_function_of_u(expr):
    with pytest.raises(ProfileError, match="function of u alone"):
        Pattern(expr, {})


def test_profile_constant_rejected():
    with pytest.raises(ProfileError, match="does not depend on u"):
        Pattern("3", {})


def test_profile_unparsable():
    with pytest.raises(ProfileError, match="cannot parse"):
        Pattern("u**", {})


def test_replace_keeps_validation():
    with pytest.raises(ConfigError):
        dataclasses.replace(paper_setup().camera, fx=-1.0)

"""Setups from TOML files and dicts, and back."""

import pytest

from ebvs_cert.exceptions import ConfigError
from ebvs_cert.setup import load_setup, paper_setup, setup_to_toml, write_setup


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


def test_write_and_read_back(tmp_path):
    s = paper_setup().replace(control={"K": 2.5}, orbit={"a": 0.12})
    p = write_setup(tmp_path / "s.toml", s)
    assert load_setup(p) == s
    assert load_setup(s.to_dict()) == s
    assert setup_to_toml(s, only_changed=True).count("=") == 2

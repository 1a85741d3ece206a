"""The sampled loop's rate against the grid's phase, drawn: the markers are the certificates."""

import numpy as np
import pytest

from ebvs_cert.certify.loop_models import certify_sampled_loop
from ebvs_cert.certify.loop_plots import plot_phase_rates
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.setup import paper_setup


@pytest.fixture(scope="module")
def cert():
    return certify_sampled_loop(paper_setup(), phases=3, refine=False, iss=False)


def _line(fig, label_start):
    (ax,) = fig.axes
    (line,) = [ln for ln in ax.get_lines() if ln.get_label().startswith(label_start)]
    return line


def test_markers_are_the_phases_computed(cert):
    fig = plot_phase_rates(cert)
    cases = sorted(cert.to_dict()["cases"], key=lambda c: c["phase"])
    exact = _line(fig, "exact rate")
    assert np.allclose(exact.get_xdata(), [c["phase"] * 1e3 for c in cases])
    assert np.allclose(exact.get_ydata(), [c["rate"] for c in cases])
    assert np.allclose(_line(fig, "certified rate").get_ydata(), [c["certified_rate"] for c in cases])
    star = _line(fig, "the simulator's")
    assert star.get_xdata()[0] == 0.0 and star.get_ydata()[0] == pytest.approx(cert.running_phase["rate"])


def test_writes_a_png(cert, tmp_path):
    out = tmp_path / "rates.png"
    plot_phase_rates(cert.to_dict(), out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_refuses_a_model_without_a_grid():
    with pytest.raises(ConfigError, match="sampled model"):
        plot_phase_rates({"model": "plant", "cases": []})

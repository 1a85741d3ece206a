"""Every figure, read as a control engineer reads it: quantities with units, titles that say what
is shown, legends off the data, the time range stated, outliers not flattening a panel, and the
CLI saying which file it wrote.

Each figure is drawn (Agg) from a small real computation: a 4 x 4 stability map, an 8 s closed
loop whose target switches at 4 s (the Fig. 5B situation), the runtime on the recorded run, one
design evaluation.
"""

import csv
import dataclasses
import math
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from ebvs_cert.certify.corollaries import corollary1  # noqa: E402
from ebvs_cert.certify.maps import _corollary1_over_amplitude, plot_stability_map, stability_map  # noqa: E402
from ebvs_cert.cli.main import main  # noqa: E402
from ebvs_cert.paper.figures import plot_fig5  # noqa: E402
from ebvs_cert.runtime.actuators import NullActuator  # noqa: E402
from ebvs_cert.runtime.log import plot_run_log, read_run_log  # noqa: E402
from ebvs_cert.runtime.loop import RuntimeConfig, run  # noqa: E402
from ebvs_cert.sim.closed_loop import SimConfig, plot_simulation, simulate  # noqa: E402
from ebvs_cert.sim.plots import robust_limits  # noqa: E402

UNIT = re.compile(r"\[[^\]]+\]")
#: The first window's latency the issue measured (a start-up outlier) [us].
STARTUP_LATENCY_US = 250_000.0


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _bbox(artist, fig):
    return artist.get_window_extent(fig.canvas.get_renderer())


def assert_readable(fig, axes):
    """Labels with units on both axes, a title, and every legend clear of every data panel."""
    fig.canvas.draw()
    for ax in axes:
        assert UNIT.search(ax.get_xlabel()), f"x label without unit: {ax.get_xlabel()!r}"
        assert UNIT.search(ax.get_ylabel()), f"y label without unit: {ax.get_ylabel()!r}"
        assert ax.get_title().strip(), "panel without a title"
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
    assert legends, "no legend"
    for leg in legends:
        lb = _bbox(leg, fig)
        for ax in axes:
            assert not lb.overlaps(_bbox(ax, fig)), f"legend {[t.get_text() for t in leg.get_texts()]} on a panel"


# ------------------------------------------------------------------ stability map
@pytest.fixture(scope="module")
def small_map(paper):
    return stability_map(paper, n=4, sdp_n=2, delta=(0.01, 2.0))


def test_stability_map_both_panels_carry_corollary1_and_the_sdp_points(small_map, paper):
    m = small_map
    fig = plot_stability_map(m, None, paper)
    left, right = fig.axes[:2]
    assert_readable(fig, (left, right))
    assert fig.get_suptitle().strip()
    ok = np.isfinite(m.sdp_points[:, 2])
    assert ok.any()
    for ax, y, lo, hi in ((left, m.sdp_points[:, 1], m.delta[0], m.delta[-1]),
                          (right, np.sqrt(m.sdp_points[:, 1] / m.K), m.amplitude[0], m.amplitude[-1])):
        hatched = [c for c in ax.collections if any(h for h in (getattr(c, "hatches", None) or []))]
        assert hatched, f"no Corollary 1 hatching on {ax.get_title()!r}"
        circles = [ln for ln in ax.lines if ln.get_marker() == "o"]
        shown = np.concatenate([ln.get_ydata() for ln in circles]) if circles else np.empty(0)
        want = np.sort(y[ok & (y >= lo) & (y <= hi)])
        assert len(want) and np.allclose(np.sort(shown), want), "SDP-certified points missing"
    # the right panel's hatching is Corollary 1 itself at each (a, omega) of the grid
    cor = _corollary1_over_amplitude(m)
    for j, a in enumerate(m.amplitude):
        for i, w in enumerate(m.omega):
            assert cor[j, i] == corollary1(m.p1, float(a), float(w), m.K).certified
    assert cor.any() and not cor.all()


def test_stability_map_without_out_says_where_it_wrote(small_map, tmp_path, monkeypatch, capsys):
    import ebvs_cert.cli.certify as cli_certify

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli_certify, "stability_map", lambda *a, **k: small_map)
    assert main(["stability-map"]) == 0
    written = (tmp_path / "stability_map.png").resolve()
    assert written.stat().st_size > 10_000
    assert str(written) in capsys.readouterr().out


# ------------------------------------------------------------------ closed loop, Fig. 5B situation
@pytest.fixture(scope="module")
def switched(paper):
    """8 s with the target switched by +-0.085 m at 4 s (patterns widened, as Fig. 5B's run)."""
    wide = dataclasses.replace(paper, pattern_q=dataclasses.replace(paper.pattern_q, u_range=(-2000, 2000)),
                               pattern_l=dataclasses.replace(paper.pattern_l, u_range=(-2000, 2000)))
    return simulate(wide, SimConfig(duration=8.0, target_switch=4.0, target_offset=0.085, progress=False))


def _off_scale(ax):
    """Samples of the panel's lines beyond its y-limits."""
    lo, hi = ax.get_ylim()
    y = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in ax.lines if len(ln.get_ydata()) > 2])
    y = y[np.isfinite(y)]
    return int(((y < lo) | (y > hi)).sum())


def test_simulation_figure_states_range_units_and_keeps_estimates_on_scale(switched, paper):
    r = switched
    fig = plot_simulation(r, None, paper.orbit.a, paper.orbit.omega)
    assert_readable(fig, fig.axes)
    title = fig.get_suptitle()
    assert title and "events in the loop" != title.strip() and "8 s" in title
    by_title = {ax.get_title(): ax for ax in fig.axes}
    est = [ax for t, ax in by_title.items() if t.startswith("estimate of")]
    assert len(est) == 2
    for ax in fig.axes:  # every panel states its time range, and shows that range
        if ax.get_xlabel().startswith("t "):
            x0, x1 = ax.get_xlim()
            assert f"{x0:.1f}-{x1:.1f} s" in ax.get_title() or f"{x0:.0f}-{x1:.1f} s" in ax.get_title()
    truth = {"x xdot": (r.x - r.target) * r.v, "xdot": r.v}
    for ax in est:
        x0, x1 = ax.get_xlim()
        sel = (r.t >= x0) & (r.t <= x1)
        true = truth["x xdot" if "x xdot" in ax.get_title() else "xdot"][sel]
        lo, hi = ax.get_ylim()
        span = true.max() - true.min()
        # the limits follow the data: they hold the true signal and are not a multiple of it
        assert lo <= np.percentile(true, 1) and hi >= np.percentile(true, 99)
        assert hi - lo <= 3 * span, (ax.get_title(), (lo, hi), span)
        n = _off_scale(ax)
        notes = [t.get_text() for t in ax.texts]
        assert (n > 0) == any("off scale" in t for t in notes)
        if n:
            assert any(t.startswith(f"{n} samples") for t in notes), notes
    # the target's jump makes v_hat spike (the +-12 of the issue): that spike is off scale, not the scale
    v_ax = next(ax for ax in est if "x xdot" not in ax.get_title())
    assert np.nanmax(np.abs(r.v_hat[r.t >= v_ax.get_xlim()[0]])) > v_ax.get_ylim()[1]


def test_fig5_paper_form_is_labelled(switched, paper):
    fig = plot_fig5(switched, paper.orbit.a, paper.orbit.omega)
    assert_readable(fig, fig.axes)
    assert fig.get_suptitle().strip()
    assert all(f"{switched.t[-1]:.1f} s" in ax.get_title() for ax in fig.axes)


def test_simulate_plot_without_extension_reports_the_file_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--ideal", "--duration", "0.5", "--plot", "run"]) == 0
    out = capsys.readouterr().out
    assert str((tmp_path / "run.png").absolute()) in out and (tmp_path / "run.png").exists()
    assert not (tmp_path / "run").exists()


def test_figure_path_that_is_a_folder_is_refused(tmp_path, capsys):
    assert main(["simulate", "--duration", "1", "--plot", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


# ------------------------------------------------------------------ run log
def test_run_log_figure_keeps_the_startup_outlier_off_the_latency_scale(paper, recording, tmp_path):
    log = tmp_path / "run.csv"
    run((recording.events[i:i + 20000] for i in range(0, 200000, 20000)), NullActuator(), paper,
        RuntimeConfig(), log_path=log)
    # the runtime's own log, with the first window's latency the issue measured on a cold start; the
    # other latencies are set to a fixed spread (measured ones carry this machine's load in their tail)
    rows = list(csv.reader(log.open()))
    col = rows[0].index("latency_us")
    for i, row in enumerate(rows[1:]):
        row[col] = f"{80.0 + 20.0 * math.sin(0.7 * i):.2f}"
    rows[1][col] = f"{STARTUP_LATENCY_US:.2f}"
    cold = tmp_path / "cold.csv"
    with cold.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    fig = plot_run_log(cold, tmp_path / "cold.png")
    assert len(fig.axes) == 3
    assert_readable(fig, fig.axes[-1:])
    assert fig.get_suptitle().strip() and all(ax.get_title() and UNIT.search(ax.get_ylabel()) for ax in fig.axes)
    lat = fig.axes[2]
    lo, hi = lat.get_ylim()
    rest = read_run_log(cold)["latency_us"][1:] * 1e-3
    assert hi < STARTUP_LATENCY_US * 1e-3 / 5, "the start-up window flattens the latency panel"
    assert hi >= np.percentile(rest, 99) and lo <= np.percentile(rest, 1)
    assert any("off scale" in t.get_text() and "250 ms" in t.get_text() for t in lat.texts)
    assert (tmp_path / "cold.png").stat().st_size > 5000


def test_robust_limits_keep_the_bulk_and_count_the_rest():
    v = np.r_[250.0, np.sin(np.linspace(0.0, 20.0, 500)), np.nan]
    lo, hi, n = robust_limits(v)
    assert n == 1 and -1.2 < lo < -0.99 and 0.99 < hi < 1.2
    lo, hi, n = robust_limits(np.sin(np.linspace(0.0, 20.0, 500)))
    assert n == 0
    assert robust_limits([np.nan]) == (-1.0, 1.0, 0)


def test_values_past_the_fence_but_inside_the_padding_are_not_off_scale():
    """A flat series (zero bulk span) with a few values just past it: the padded limits hold
    them, so none is counted off scale and the panel's note has nothing to point at (a clean
    CI run's latency panel: 'All-NaN slice' in clip_axis)."""
    import matplotlib.pyplot as plt

    from ebvs_cert.sim.plots import clip_axis

    v = np.r_[np.full(1190, 0.02), 0.021, 0.03, 0.05]
    lo, hi, n = robust_limits(v)
    assert n == 0 and lo < 0.02 and hi > 0.05
    fig, ax = plt.subplots()
    ax.plot(np.arange(v.size), v)
    assert clip_axis(ax, np.arange(v.size), [v], "ms", what="windows") == 0
    far = np.r_[v, 5.0]
    lo, hi, n = robust_limits(far)
    assert n == 1 and hi < 5.0
    assert clip_axis(ax, np.arange(far.size), [far], "ms", what="windows") == 1
    plt.close(fig)


# ------------------------------------------------------------------ design
def test_design_figure_is_labelled_and_leaves_pyplot_alone(paper, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from ebvs_cert.design import evaluate
    from ebvs_cert.design.report import plot_design
    from ebvs_cert.design.search import DesignResult

    ev = evaluate(paper)
    result = DesignResult(feasible=True, objective="radius", best=ev, setup=paper, baseline=ev, evaluations=(ev,),
                          reason="the paper's gains, evaluated")
    drawn = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (drawn.append(self), save(self, *a, **k))[1])
    backend, open_figures = matplotlib.get_backend(), plt.get_fignums()
    p = plot_design(result, tmp_path / "design.png")
    assert p.stat().st_size > 10_000
    assert matplotlib.get_backend() == backend and plt.get_fignums() == open_figures
    (fig,) = drawn
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)  # a bare Figure has no renderer of its own to measure the legends with
    assert_readable(fig, fig.axes)
    assert fig.get_suptitle().strip()

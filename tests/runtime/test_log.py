"""The per-window run log: written by the loop, read back as columns, plotted."""

import numpy as np

from ebvs_cert.runtime.log import LOG_FIELDS, open_run_log, plot_run_log, read_run_log
from ebvs_cert.runtime.loop import RuntimeConfig, run


def test_log_roundtrip_by_value(tmp_path):
    rows = [[0, 5000, 3, -2, 40, "0.125", "-0.5", "0.25", "12.50", 0, "ok"],
            [1, 10000, -1, 4, 7, "nan", "nan", "0", "0", 3, "event storm"]]
    fh, writer = open_run_log(tmp_path / "l.csv")
    for r in rows:
        writer.writerow(r)
    fh.close()
    log = read_run_log(tmp_path / "l.csv")
    assert tuple(log) == LOG_FIELDS
    np.testing.assert_array_equal(log["window"], [0, 1])
    np.testing.assert_array_equal(log["n_q"], [3, -1])
    np.testing.assert_array_equal(log["u"], [0.25, 0.0])
    assert np.isnan(log["xv_hat"][1]) and list(log["status"]) == ["ok", "event storm"]


def test_empty_log(tmp_path):
    fh, _ = open_run_log(tmp_path / "e.csv")
    fh.close()
    log = read_run_log(tmp_path / "e.csv")
    assert set(log) == set(LOG_FIELDS) and all(len(v) == 0 for v in log.values())


def test_loop_log_matches_commands(paper, recording, tmp_path, recorder, chunks):
    act = recorder()
    s = run(chunks(recording.events[:200000]), act, paper, RuntimeConfig(), log_path=tmp_path / "r.csv")
    log = read_run_log(tmp_path / "r.csv")
    assert s.log == str(tmp_path / "r.csv") and len(log["u"]) == s.windows == len(act.commands)
    np.testing.assert_array_equal(log["window"], [c[0] for c in act.commands])
    np.testing.assert_array_equal(log["t_end_us"], [c[1] for c in act.commands])
    np.testing.assert_array_equal(log["u"], [float(f"{c[2]:.9g}") for c in act.commands])  # 9 digits
    fig = plot_run_log(tmp_path / "r.csv", tmp_path / "r.png")
    assert len(fig.axes) == 3 and (tmp_path / "r.png").stat().st_size > 5000

# %% [markdown]
# # 6. Real recordings: read them, count events in kernels, replay one through the runtime
#
# Two short recordings from real Prophesee cameras live in `../shared/data` beside the project
# (see its README: an EVT 3.0 file from a Gen4.1 sensor, 1280 x 720, and an EVT 2.0 file from a
# Gen3 sensor, 640 x 480). They show a real scene, not the paper's monitor, so the counts mean no
# position; what they exercise is everything between the camera's bytes and the motor command:
# the decoders, the kernel counts, the runtime loop with its watchdog, and its log.
#
# When the folder is absent (a checkout without `../shared`), every step below prints that it was
# skipped and does nothing else. Everything here takes a few seconds, so there is no quick mode.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import ebvs_cert as ec
from ebvs_cert.events import event_info, setup_kernels
from ebvs_cert.runtime import read_run_log
from ebvs_cert.runtime.actuators import SimActuator

DATA = Path(ec.__file__).resolve().parents[1].parent / "shared" / "data"
files = {"EVT 3.0": DATA / "evt3_sample.raw", "EVT 2.0": DATA / "evt2_sample.raw"}
recordings = {name: p for name, p in files.items() if p.is_file()}
if len(recordings) < len(files):
    print(f"skipped: {', '.join(sorted(set(files) - set(recordings)))} recording(s) not found in {DATA}; "
          "the steps below do nothing for them")
print("recordings:", {name: p.name for name, p in recordings.items()})

# %% [markdown]
# ## What is in the files
#
# `event_info` streams a file and reports its format (from the header), sensor size, events and
# polarities, and the time span (the same as `ebvs-cert events info FILE`). `ec.open_events` gives
# the events themselves as chunks of a structured array (t [us], x, y, p).

# %%
events = {}
for name, path in recordings.items():
    info = event_info(path)
    span_ms = (info["t_last_us"] - info["t_first_us"]) / 1e3
    print(f"{name}: {path.name}, format {info['format']}, {info['width']} x {info['height']} px, "
          f"{info['events']:,} events ({info['positive'] / info['events']:.1%} ON), {span_ms:.2f} ms, "
          f"warnings: {info['warnings'] or 'none'}")
    events[name] = (np.concatenate([c for c in ec.open_events(path) if len(c)]), info)

# %% [markdown]
# ## Where the kernels sit
#
# The paper's setup places two 40 x 40 px kernels 150 px above and below the sensor's centre: K1 over
# the quadratic pattern and K2 over the linear one. On the 640 x 480 sensor the same kernels sit
# around that sensor's centre (the setup's `[camera] width` and `height`). The figure shows where
# each recording's events fall, with the two kernels drawn on top.

# %%
setups = {name: ec.paper_setup().replace(camera={"width": info["width"], "height": info["height"]})
          for name, (_, info) in events.items()}
kernels = {name: setup_kernels(s) for name, s in setups.items()}
if events:
    fig, axes = plt.subplots(1, len(events), figsize=(6.5 * len(events), 4.2), constrained_layout=True,
                             squeeze=False)
    for ax, (name, (ev, info)) in zip(axes[0], events.items()):
        W, H = info["width"], info["height"]
        img = np.zeros((H, W))
        np.add.at(img, (ev["y"], ev["x"]), 1)
        im = ax.imshow(np.log10(1 + img), origin="upper", cmap="magma", extent=(0, W, H, 0))
        for k, (box, col) in enumerate(zip(kernels[name], ("cyan", "lime"))):
            ax.add_patch(plt.Rectangle((box.x0, box.y0), box.width, box.height, fill=False, ec=col, lw=1.5,
                                       label=f"K{k + 1} ({box.width} x {box.height} px)"))
        span = (info["t_last_us"] - info["t_first_us"]) / 1e3
        ax.set(xlabel="sensor column x [px]", ylabel="sensor row y [px]",
               title=f"{name}: events per pixel over the whole {span:.1f} ms")
        fig.colorbar(im, ax=ax, label="log10(1 + events per pixel)")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.15), ncol=2, fontsize=8)

# %% [markdown]
# ## Count events in the kernels
#
# `ec.count_file(path, kernels, window_us)` decodes and counts in one compiled pass: the net count
# (ON minus OFF) of each kernel in each window, which is what Theorem 1 turns into the estimates.
# The numpy route (decode, then masks and bincount) must give the same counts. The counts run up to
# the last window with an event in some kernel, which may end before the recording does.

# %%
counts = {}
for name, path in recordings.items():
    c = ec.count_file(path, kernels[name], window_us=1000)
    ref = ec.count_file(path, kernels[name], window_us=1000, method="numpy")
    assert np.array_equal(c.net, ref.net)
    counts[name] = c
    print(f"{name}: {c.net.shape[0]} windows of 1 ms, {c.in_kernels:,} events in the kernels, "
          f"net per window K1 {c.net[:, 0].min()}..{c.net[:, 0].max()}, K2 {c.net[:, 1].min()}..{c.net[:, 1].max()} "
          "(the numpy route agrees)")
if counts:
    fig, axes = plt.subplots(1, len(counts), figsize=(6.5 * len(counts), 3.6), constrained_layout=True, squeeze=False)
    for ax, (name, c) in zip(axes[0], counts.items()):
        t_ms = np.arange(len(c.net)) * c.window_us / 1e3
        for k in range(c.net.shape[1]):
            ax.step(t_ms, c.net[:, k], where="post", label=f"K{k + 1}")
        ax.axhline(0, color="k", lw=0.5)
        ax.set(xlabel="window start [ms] from the first event", ylabel="net count ON - OFF [events]",
               title=f"{name}: net counts per 1 ms window, up to the last event in a kernel")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        ax.grid(alpha=0.3)

# %% [markdown]
# ## Replay a recording through the runtime
#
# `ec.run(source, actuator, setup)` is the robot's loop: per window the streaming counts, the median,
# the estimates, the generated C law, saturation and the watchdog, then the command to the
# actuator. With the `sim` actuator the command drives the simulated plant (starting on the orbit),
# so a replay runs the whole chain without a car. We replay the EVT 2.0 recording, the longer one, at
# the paper's 5 ms window, writing the per-window log (`--log` on the command line).

# %%
replay = "EVT 2.0" if "EVT 2.0" in recordings else next(iter(recordings), None)
if replay is None:
    print("skipped: no recording to replay")
else:
    s = setups[replay]
    act = SimActuator(s, s.control.dt)
    summary = ec.run(ec.open_source(str(recordings[replay])), act, s, log_path="run.csv")
    d = summary.to_dict()
    print(f"{replay}: {d['windows']} windows, {d['events']:,} events, safe stop: {d['safe_stop']} ({d['reason']}); "
          f"latency p50 {d['latency_us_p50']:.0f} us, max {d['latency_us_max']:.0f} us")
    log = read_run_log("run.csv")
    print("log columns:", list(log))
    print("commands u:", np.round(log["u"], 4))

# %% [markdown]
# The run log, plotted by the library (`ec.plot_run_log`, as `ebvs-cert run --log` users would):
# net counts, estimates and command, and the window-to-command latency. Where K2 sees no event (the
# counts above say whether it does), v_hat = 0, the feedback term of law (8) vanishes and the
# commands are the orbit's feed-forward alone.

# %%
if replay is not None:
    fig = ec.plot_run_log("run.csv")

# %% [markdown]
# ## The watchdog
#
# The same recording with 1 ms windows: the per-window counts of a real scene that is not the paper's
# monitor soon give an estimate outside its valid range (`RuntimeConfig.xv_max`, `v_max`), and the
# watchdog stops the car. The log records the safe stop (u = 0, flagged) and its reason.

# %%
if replay is not None:
    fast = setups[replay].replace(control={"dt": 0.001})
    summary = ec.run(ec.open_source(str(recordings[replay])), SimActuator(fast, 0.001), fast, log_path="run_1ms.csv")
    print(f"1 ms windows: {summary.windows} windows, safe stop: {summary.stopped}, reason: {summary.reason}")
    log = read_run_log("run_1ms.csv")
    print("last windows' status:", [str(x) for x in log["status"][-3:]], " flags:", log["flags"][-3:].astype(int).tolist())
    fig = ec.plot_run_log("run_1ms.csv")

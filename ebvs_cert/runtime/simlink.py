"""Sim-in-the-loop: the simulator as a camera process on loopback.

:func:`camera_process` runs the plant and the DVS model in real time, streams each
window's events as EVT 3.0 words in UDP datagrams (as a camera would stream them) and
applies the latest duty command received on its own UDP port (the packet of
:mod:`ebvs_cert.runtime.actuators`) to the plant. The runtime, in another process, closes the
loop: ``ebvs-cert run --source udp://127.0.0.1:PORT --actuator udp://127.0.0.1:PORT``.
:func:`sim_in_the_loop` starts the camera process and runs the runtime here.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import socket
import time
from typing import Any

import numpy as np

from ..events import encode_evt3
from ..setup import Setup, paper_setup
from ..sim.closed_loop import orbit_metrics
from ..sim.dvs import DvsCamera, DvsParams, load_camera_kernels
from ..sim.kernels import bind_plant
from ..sim.study import calibrate_alphas
from .actuators import PACKET, UdpActuator, unpack_command
from .loop import RuntimeConfig, run
from .sources import UdpEvt3Source

__all__ = ["camera_process", "sim_in_the_loop"]

#: Largest datagram the camera process sends [bytes].
MAX_DATAGRAM = 60000
#: RK4 sub-steps (and event-interpolation intervals) per window of the camera process.
SUBSTEPS = 20
#: Orbit metrics over the last this many seconds of a run [s].
METRICS_TAIL = 8.0


def camera_process(setup: Setup, events_addr: tuple[str, int], command_port: int, duration: float,
                   result_queue: Any = None, start_delay: float = 0.2,
                   silence_after: float | None = None) -> dict[str, Any]:
    """Plant + event camera in real time; returns (and queues) the trajectory and command stats.

    Each window: wait briefly for the command computed from the previous window, hold it
    while the plant is integrated (RK4), turn the motion into events and send them as EVT 3.0
    words, ending with the time words of the window's end (as a camera streams them).

    Parameters
    ----------
    setup : Setup
        Plant, camera, kernels and window.
    events_addr : tuple of (str, int)
        Where the event datagrams go (the runtime's source).
    command_port : int
        Loopback UDP port the commands arrive on.
    duration : float
        Simulated (and wall-clock) time [s].
    result_queue : multiprocessing.Queue, optional
        Also put the result here (the process's way back).
    start_delay : float
        Wait [s] before the first window (the runtime's start-up).
    silence_after : float, optional
        Stop sending events after this many seconds (tests of the watchdog).

    Returns
    -------
    dict
        ``t``, ``x``, ``v``, ``u`` per window, ``commands_received``, ``error`` (None, or why
        the camera stopped: the robot left the pattern) and ``late_seconds``.
    """
    dt = setup.control.dt
    n = int(round(duration / dt))
    pl = setup.plant
    pf = np.array([pl.p1_fwd, pl.p2_fwd, pl.p3_fwd])
    pb = np.array([pl.p1_bwd, pl.p2_bwd, pl.p3_bwd])
    cam = DvsCamera(setup, DvsParams(), store_events=True)
    ev_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd.bind(("127.0.0.1", command_port))
    cmd.setblocking(False)
    x, v = 0.0, setup.orbit.a * setup.orbit.omega
    cam.start(x)
    u = 0.0
    received = 0
    X = np.empty(n)
    V = np.empty(n)
    U = np.empty(n)
    bt, bx, bv = np.empty(SUBSTEPS + 1), np.empty(SUBSTEPS + 1), np.empty(SUBSTEPS + 1)
    error = None
    # the first window's kernels (plant, camera, encoder) are loaded before the clock starts,
    # on a throwaway camera: loading (after an install, building) the compiled kernels is start-up
    plant = bind_plant(SUBSTEPS, pf, pb, pl.beta, bt, bx, bv)
    plant(x, v, 0.0, 0.0, dt)
    encode_evt3(load_camera_kernels(setup, DvsParams(), bt, bx))
    time.sleep(start_delay)
    wall0 = time.perf_counter()
    for k in range(n):
        # the command computed from the previous window: wait for it briefly (a real car
        # applies whatever arrived; the runtime answers within a few hundred microseconds)
        deadline = time.perf_counter() + (0.5 * dt if k else 0.0)
        got = k == 0
        while True:
            try:
                data = cmd.recv(64)
            except BlockingIOError:
                if got or time.perf_counter() > deadline:
                    break
                time.sleep(5e-5)
                continue
            if len(data) == PACKET.size:
                seq, _, u, _ = unpack_command(data)
                received += 1
                got = got or seq >= k - 1
        X[k], V[k], U[k] = x, v, u
        x, v = plant(x, v, float(u), k * dt, dt)
        try:
            cam.advance(bt, bx)
        except Exception as exc:  # the robot left the pattern: the camera sees nothing more
            error = str(exc)
            n = k + 1
            X, V, U = X[:n], V[:n], U[:n]
            break
        ev = cam.pop_events()
        if silence_after is None or k * dt < silence_after:
            ev = ev[np.argsort(ev["t"], kind="stable")]
            t_end = int(round((k + 1) * dt * 1e6))  # time words at the window's end, as a camera sends
            marker = np.array([(0x8 << 12) | ((t_end >> 12) & 0xFFF), (0x6 << 12) | (t_end & 0xFFF)], np.uint16)
            words = np.concatenate([encode_evt3(ev), marker]).astype("<u2").tobytes()
            for i in range(0, len(words), MAX_DATAGRAM):
                ev_sock.sendto(words[i:i + MAX_DATAGRAM], events_addr)
        ahead = (k + 1) * dt - (time.perf_counter() - wall0)
        if ahead > 0:
            time.sleep(ahead)
    ev_sock.close()
    cmd.close()
    out = {"t": np.arange(n) * dt, "x": X, "v": V, "u": U, "commands_received": received, "error": error,
           "late_seconds": max(0.0, (time.perf_counter() - wall0) - duration)}
    if result_queue is not None:
        result_queue.put(out)
    return out


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def sim_in_the_loop(setup: Setup | None = None, duration: float = 20.0, log_path: str | None = None,
                    silence_after: float | None = None, cfg: RuntimeConfig | None = None) -> dict[str, Any]:
    """Camera process + runtime here over loopback UDP; returns orbit metrics and latency.

    Without calibrated constants in the setup, they are identified first by
    :func:`ebvs_cert.sim.study.calibrate_alphas` (the paper's procedure).

    Parameters
    ----------
    setup : Setup, optional
        The loop; the paper's setup by default.
    duration : float
        Real time the camera process runs [s].
    log_path : str, optional
        The runtime's per-window CSV log.
    silence_after : float, optional
        The camera stops sending after this many seconds (the watchdog must stop the car).
    cfg : RuntimeConfig, optional
        The runtime's options.

    Returns
    -------
    dict
        :func:`~ebvs_cert.sim.closed_loop.orbit_metrics` of the last 8 s of the camera's
        trajectory, the :class:`~ebvs_cert.runtime.loop.RunSummary` fields, and
        ``commands_received``, ``camera_late_seconds``, ``duration``, ``camera_error``,
        ``max_abs_x``.
    """
    setup = setup or paper_setup()
    if setup.control.alpha_q is None or setup.control.alpha_l is None:
        aq, al = calibrate_alphas(setup)
        setup = dataclasses.replace(setup, control=dataclasses.replace(setup.control, alpha_q=aq, alpha_l=al))
    src = UdpEvt3Source("127.0.0.1", 0, setup.camera.width, setup.camera.height)
    cmd_port = _free_udp_port()
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=camera_process, args=(setup, src.address, cmd_port, duration, q, 1.0,
                                                    silence_after), daemon=True)
    proc.start()
    act = UdpActuator("127.0.0.1", cmd_port)
    try:
        summary = run(src, act, setup, cfg or RuntimeConfig(), log_path=log_path)
        traj = q.get(timeout=duration + 60)
    finally:
        act.close()
        proc.join(timeout=10)
        if proc.is_alive():
            proc.terminate()
    m = orbit_metrics(traj["t"], traj["x"], traj["v"], setup.orbit.a, setup.orbit.omega,
                      tail=METRICS_TAIL)
    return {**m, **summary.to_dict(), "commands_received": traj["commands_received"],
            "camera_late_seconds": traj["late_seconds"], "duration": duration, "camera_error": traj["error"],
            "max_abs_x": float(np.abs(traj["x"]).max())}

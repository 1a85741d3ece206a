"""Actuators: the command packet, UDP, errors, the plant stand-in, the QCar through a PAL stand-in."""

import socket
import sys
import types

import numpy as np
import pytest

from ebvs_cert.exceptions import ActuatorError
from ebvs_cert.runtime.actuators import (
    FLAG_SAFE_STOP,
    FLAG_WATCHDOG,
    PACKET,
    NullActuator,
    QCarActuator,
    SimActuator,
    UdpActuator,
    open_actuator,
    pack_command,
    unpack_command,
)
from ebvs_cert.runtime.protocols import Actuator


def test_udp_actuator_packet():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2)
    act = open_actuator(f"udp://127.0.0.1:{rx.getsockname()[1]}")
    assert isinstance(act, UdpActuator)
    act.send(7, 123456, 0.25, 0)
    data = rx.recv(64)
    assert len(data) == PACKET.size == 24
    assert unpack_command(data) == (7, 123456, 0.25, 0)
    act.close()
    rx.close()


@pytest.mark.parametrize("seq, t_us, u, flags", [(0, 0, 0.0, 0), (2**32 - 1, -5, -1.0, FLAG_SAFE_STOP),
                                                 (12, 2**40, 0.5, FLAG_SAFE_STOP | FLAG_WATCHDOG)])
def test_packet_roundtrip_by_value(seq, t_us, u, flags):
    """u is a float32 on the wire: values exact in float32 come back equal."""
    assert unpack_command(pack_command(seq, t_us, u, flags)) == (seq, t_us, u, flags)
    assert unpack_command(pack_command(2**32 + seq, t_us, u, flags))[0] == seq  # seq wraps


def test_actuator_errors():
    with pytest.raises(ActuatorError, match="Quanser"):
        open_actuator("qcar")
    with pytest.raises(ActuatorError, match="unknown actuator"):
        open_actuator("can0")
    with pytest.raises(ActuatorError, match="HOST:PORT"):
        open_actuator("udp://nohost")
    with pytest.raises(ActuatorError, match="bad magic"):
        unpack_command(b"XXXX" + bytes(20))
    with pytest.raises(ActuatorError, match="bytes"):
        unpack_command(bytes(23))


def test_sim_actuator_moves_the_plant(paper):
    act = SimActuator(paper, paper.control.dt)
    for k in range(100):
        act.send(k, k * 5000, 0.1)
    assert act.history[-1][3] > 0.5  # a constant positive duty drives it forward


def test_sim_actuator_is_deterministic(paper):
    a, b = SimActuator(paper, paper.control.dt), open_actuator("sim", paper, paper.control.dt)
    for k, u in enumerate(np.linspace(-0.3, 0.3, 50)):
        a.send(k, k * 5000, float(u))
        b.send(k, k * 5000, float(u))
    np.testing.assert_array_equal(np.array(a.history), np.array(b.history))


def test_actuators_satisfy_the_protocol(paper):
    for act in (NullActuator(), SimActuator(paper), open_actuator("null")):
        assert isinstance(act, Actuator)


def test_qcar_actuator(monkeypatch):
    calls = []

    class QCar:
        def __init__(self, readMode, frequency):  # noqa: N803 - PAL's names
            calls.append(("open", readMode, frequency))

        def write(self, throttle, steering):
            calls.append(("write", throttle, steering))

        def terminate(self):
            calls.append(("terminate",))

    for name in ("pal", "pal.products"):
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    mod = types.ModuleType("pal.products.qcar")
    mod.QCar = QCar
    monkeypatch.setitem(sys.modules, "pal.products.qcar", mod)
    act = open_actuator("qcar", dt=0.005)
    assert isinstance(act, QCarActuator)
    act.send(0, 5000, 0.12)
    act.send(1, 10000, 0.2, FLAG_SAFE_STOP)  # a safe stop writes zero whatever u says
    with pytest.raises(ActuatorError, match="non-finite"):
        act.send(2, 15000, float("nan"))
    act.close()
    assert calls == [("open", 1, 200), ("write", 0.12, 0.0), ("write", 0.0, 0.0), ("write", 0.0, 0.0),
                     ("terminate",)]
    monkeypatch.setitem(sys.modules, "pal.products.qcar", None)
    with pytest.raises(ActuatorError, match="PAL"):
        open_actuator("qcar")

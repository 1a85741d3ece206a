"""Actuators: where the runtime's duty command goes.

* ``udp://HOST:PORT``: one datagram per command, the packet below;
* ``serial:DEVICE``: the same packet over a serial line (pyserial, optional);
* ``qcar``: the Quanser QCar through the PAL library (imported lazily);
* ``sim``: the plant model integrated with the commands (for replays and tests);
* ``null``: accept and drop (logging only).

Command packet (little-endian, 24 bytes)::

    offset  type     field
    0       char[4]  magic  b"EBVS"
    4       uint32   seq    window counter, 0, 1, 2, ...
    8       int64    t_us   window end, sensor time [us]
    16      float32  u      duty command, already saturated and never NaN
    20      uint32   flags  bit 0: safe stop (u is 0), bit 1: watchdog tripped
"""

from __future__ import annotations

import math
import socket
import struct
from dataclasses import dataclass

import numpy as np

from ..exceptions import ActuatorError

__all__ = ["PACKET", "pack_command", "unpack_command", "open_actuator",
           "UdpActuator", "SerialActuator", "QCarActuator", "SimActuator", "NullActuator"]

PACKET = struct.Struct("<4sIqfI")
MAGIC = b"EBVS"
FLAG_SAFE_STOP = 1
FLAG_WATCHDOG = 2


def pack_command(seq: int, t_us: int, u: float, flags: int = 0) -> bytes:
    if not math.isfinite(u):
        raise ActuatorError("refusing to pack a non-finite command")
    return PACKET.pack(MAGIC, seq & 0xFFFFFFFF, int(t_us), float(u), flags)


def unpack_command(data: bytes) -> tuple[int, int, float, int]:
    if len(data) != PACKET.size:
        raise ActuatorError(f"command packet of {len(data)} bytes, expected {PACKET.size}")
    magic, seq, t_us, u, flags = PACKET.unpack(data)
    if magic != MAGIC:
        raise ActuatorError("not an ebvs command packet (bad magic)")
    return seq, t_us, u, flags


class NullActuator:
    name = "null"

    def __init__(self) -> None:
        self.sent = 0

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        pack_command(seq, t_us, u, flags)
        self.sent += 1

    def close(self) -> None:
        pass


class UdpActuator(NullActuator):
    name = "udp"

    def __init__(self, host: str, port: int) -> None:
        super().__init__()
        try:
            self.addr = (socket.gethostbyname(host), int(port))
        except (OSError, ValueError) as exc:
            raise ActuatorError(f"bad UDP actuator address {host}:{port}: {exc}") from exc
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        self.sock.sendto(pack_command(seq, t_us, u, flags), self.addr)
        self.sent += 1

    def close(self) -> None:
        self.sock.close()


class SerialActuator(NullActuator):
    name = "serial"

    def __init__(self, device: str, baud: int = 115200) -> None:
        super().__init__()
        try:
            import serial
        except ImportError as exc:
            raise ActuatorError("the serial actuator needs pyserial: pip install pyserial") from exc
        try:
            self.port = serial.Serial(device, baud, timeout=0)
        except (OSError, ValueError, serial.SerialException) as exc:
            raise ActuatorError(f"cannot open serial device {device}: {exc}") from exc

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        self.port.write(pack_command(seq, t_us, u, flags))
        self.sent += 1

    def close(self) -> None:
        self.port.close()


class QCarActuator(NullActuator):
    """The Quanser QCar through the PAL library (``pal.products.qcar``), imported lazily.

    The car is opened at the loop's rate (``QCar(readMode=1, frequency=1 / dt)``); each
    command writes the duty cycle as throttle with zero steering, a safe stop writes 0, and
    closing writes 0 before terminating the car's I/O."""

    name = "qcar"

    def __init__(self, dt: float = 0.005) -> None:
        super().__init__()
        try:
            from pal.products.qcar import QCar  # type: ignore[import-not-found]
        except ImportError as exc:
            raise ActuatorError(
                "the QCar actuator needs Quanser's PAL library (pal.products.qcar), which is not "
                "installed; install Quanser's QCar software on the car, or use udp://, serial: or sim"
            ) from exc
        self.car = QCar(readMode=1, frequency=int(round(1.0 / dt)))

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        pack_command(seq, t_us, u, flags)  # the same checks as the wire packet (finite, in range)
        self.car.write(throttle=0.0 if flags & FLAG_SAFE_STOP else float(u), steering=0.0)
        self.sent += 1

    def close(self) -> None:
        try:
            self.car.write(throttle=0.0, steering=0.0)
        finally:
            self.car.terminate()


@dataclass
class SimActuator(NullActuator):
    """The plant integrated with each command over the following window (replays and tests)."""

    setup: object = None
    dt: float = 0.005

    def __post_init__(self) -> None:
        from ..model.plant import PlantModel
        from ..setup import paper_setup

        super().__init__()
        self.setup = self.setup or paper_setup()
        self.model = PlantModel(self.setup.plant)
        self.state = np.array([0.0, self.setup.orbit.a * self.setup.orbit.omega])
        self.history: list[tuple[int, float, float, float]] = []
        self.name = "sim"

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        pack_command(seq, t_us, u, flags)
        h = self.dt / 10
        for _ in range(10):
            k1 = self.model.rhs(self.state, u)
            k2 = self.model.rhs(self.state + 0.5 * h * k1, u)
            k3 = self.model.rhs(self.state + 0.5 * h * k2, u)
            k4 = self.model.rhs(self.state + h * k3, u)
            self.state = self.state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.history.append((t_us, u, float(self.state[0]), float(self.state[1])))
        self.sent += 1


def open_actuator(spec: str, setup=None, dt: float = 0.005):
    """udp://HOST:PORT, serial:DEVICE, qcar, sim or null."""
    if spec.startswith("udp://"):
        host, _, port = spec[6:].rpartition(":")
        if not host or not port.isdigit():
            raise ActuatorError(f"UDP actuator must be udp://HOST:PORT, got {spec!r}")
        return UdpActuator(host, int(port))
    if spec.startswith("serial:"):
        return SerialActuator(spec[7:])
    if spec == "qcar":
        return QCarActuator(dt)
    if spec == "sim":
        return SimActuator(setup, dt)
    if spec == "null":
        return NullActuator()
    raise ActuatorError(f"unknown actuator {spec!r}: use udp://HOST:PORT, serial:DEV, qcar, sim or null")

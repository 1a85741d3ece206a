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

import numpy as np

from ..exceptions import ActuatorError
from ..model.plant import PlantModel
from ..setup import Setup, paper_setup

__all__ = ["PACKET", "pack_command", "unpack_command", "open_actuator",
           "UdpActuator", "SerialActuator", "QCarActuator", "SimActuator", "NullActuator"]

#: The command packet: magic, seq, t_us, u, flags (little-endian, 24 bytes).
PACKET = struct.Struct("<4sIqfI")
#: First four bytes of every command packet.
MAGIC = b"EBVS"
#: Flag bit: a safe stop (u is 0).
FLAG_SAFE_STOP = 1
#: Flag bit: the watchdog tripped.
FLAG_WATCHDOG = 2
#: RK4 sub-steps of :class:`SimActuator` per window.
SIM_SUBSTEPS = 10


def pack_command(seq: int, t_us: int, u: float, flags: int = 0) -> bytes:
    """The wire packet of one command.

    Parameters
    ----------
    seq : int
        Window counter (kept modulo 2^32).
    t_us : int
        The window's end, sensor time [us].
    u : float
        Duty command; must be finite.
    flags : int
        :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.

    Returns
    -------
    bytes
        The 24-byte :data:`PACKET`.

    Raises
    ------
    ActuatorError
        If ``u`` is not finite.

    Examples
    --------
    >>> unpack_command(pack_command(7, 123456, 0.25))
    (7, 123456, 0.25, 0)
    """
    if not math.isfinite(u):
        raise ActuatorError("refusing to pack a non-finite command")
    return PACKET.pack(MAGIC, seq & 0xFFFFFFFF, int(t_us), float(u), flags)


def unpack_command(data: bytes) -> tuple[int, int, float, int]:
    """The fields of a command packet.

    Parameters
    ----------
    data : bytes
        One received :data:`PACKET`.

    Returns
    -------
    tuple of (int, int, float, int)
        seq, t_us, u, flags.

    Raises
    ------
    ActuatorError
        If the size or the magic is wrong.
    """
    if len(data) != PACKET.size:
        raise ActuatorError(f"command packet of {len(data)} bytes, expected {PACKET.size}")
    magic, seq, t_us, u, flags = PACKET.unpack(data)
    if magic != MAGIC:
        raise ActuatorError("not an ebvs command packet (bad magic)")
    return seq, t_us, u, flags


class NullActuator:
    """Accept and drop each command, with the packet's checks (logging only).

    ``sent`` counts the commands; the other actuators derive from this one.
    """

    name = "null"

    def __init__(self) -> None:
        self.sent = 0

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        """Check the command as the wire packet would and count it.

        Parameters
        ----------
        seq : int
            Window counter.
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command (finite; 0 with a safe stop).
        flags : int
            :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.
        """
        pack_command(seq, t_us, u, flags)
        self.sent += 1

    def close(self) -> None:
        """Nothing to release."""


class UdpActuator(NullActuator):
    """One datagram per command to HOST:PORT.

    Parameters
    ----------
    host : str
        Receiver's host name or address.
    port : int
        Receiver's UDP port.
    """

    name = "udp"

    def __init__(self, host: str, port: int) -> None:
        super().__init__()
        try:
            self.addr = (socket.gethostbyname(host), int(port))
        except (OSError, ValueError) as exc:
            raise ActuatorError(f"bad UDP actuator address {host}:{port}: {exc}") from exc
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        """Send the command's packet.

        Parameters
        ----------
        seq : int
            Window counter.
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command (finite; 0 with a safe stop).
        flags : int
            :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.
        """
        self.sock.sendto(pack_command(seq, t_us, u, flags), self.addr)
        self.sent += 1

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


class SerialActuator(NullActuator):
    """The command packet over a serial line (pyserial, optional; imported on creation).

    Parameters
    ----------
    device : str
        Serial device, e.g. ``/dev/ttyUSB0``.
    baud : int
        Line speed [bit/s].
    """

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
        """Write the command's packet to the line.

        Parameters
        ----------
        seq : int
            Window counter.
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command (finite; 0 with a safe stop).
        flags : int
            :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.
        """
        self.port.write(pack_command(seq, t_us, u, flags))
        self.sent += 1

    def close(self) -> None:
        """Close the serial port."""
        self.port.close()


class QCarActuator(NullActuator):
    """The Quanser QCar through the PAL library (``pal.products.qcar``), imported lazily.

    The car is opened at the loop's rate (``QCar(readMode=1, frequency=1 / dt)``); each
    command writes the duty cycle as throttle with zero steering, a safe stop writes 0, and
    closing writes 0 before terminating the car's I/O.

    Parameters
    ----------
    dt : float
        The loop's window [s]: the car's I/O rate is 1 / dt.
    """

    name = "qcar"

    def __init__(self, dt: float = 0.005) -> None:
        super().__init__()
        try:
            from pal.products.qcar import QCar
        except ImportError as exc:
            raise ActuatorError(
                "the QCar actuator needs Quanser's PAL library (pal.products.qcar), which is not "
                "installed; install Quanser's QCar software on the car, or use udp://, serial: or sim"
            ) from exc
        self.car = QCar(readMode=1, frequency=int(round(1.0 / dt)))

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        """Write the duty as throttle (0 with a safe stop), zero steering.

        Parameters
        ----------
        seq : int
            Window counter.
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command (finite; 0 with a safe stop).
        flags : int
            :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.
        """
        pack_command(seq, t_us, u, flags)  # the same checks as the wire packet (finite, in range)
        self.car.write(throttle=0.0 if flags & FLAG_SAFE_STOP else float(u), steering=0.0)
        self.sent += 1

    def close(self) -> None:
        """Stop the car (throttle 0), then terminate its I/O."""
        try:
            self.car.write(throttle=0.0, steering=0.0)
        finally:
            self.car.terminate()


class SimActuator(NullActuator):
    """The plant integrated with each command over the following window (replays and tests).

    The state starts on the orbit at x = 0 (velocity a omega); ``history`` holds (t_us, u,
    x, xdot) after each command.

    Parameters
    ----------
    setup : Setup, optional
        Its plant and orbit; the paper's setup by default.
    dt : float
        Window length [s]: how long each command is held.
    """

    name = "sim"

    def __init__(self, setup: Setup | None = None, dt: float = 0.005) -> None:
        super().__init__()
        self.setup = setup or paper_setup()
        self.dt = dt
        self.model = PlantModel(self.setup.plant)
        self.state = np.array([0.0, self.setup.orbit.a * self.setup.orbit.omega])
        self.history: list[tuple[int, float, float, float]] = []

    def send(self, seq: int, t_us: int, u: float, flags: int = 0) -> None:
        """Integrate the plant over one window with u held (RK4).

        Parameters
        ----------
        seq : int
            Window counter.
        t_us : int
            The window's end, sensor time [us].
        u : float
            Duty command (finite; 0 with a safe stop).
        flags : int
            :data:`FLAG_SAFE_STOP`, :data:`FLAG_WATCHDOG`.
        """
        pack_command(seq, t_us, u, flags)
        h = self.dt / SIM_SUBSTEPS
        for _ in range(SIM_SUBSTEPS):
            k1 = self.model.rhs(self.state, u)
            k2 = self.model.rhs(self.state + 0.5 * h * k1, u)
            k3 = self.model.rhs(self.state + 0.5 * h * k2, u)
            k4 = self.model.rhs(self.state + h * k3, u)
            self.state = self.state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.history.append((t_us, u, float(self.state[0]), float(self.state[1])))
        self.sent += 1


def open_actuator(spec: str, setup: Setup | None = None, dt: float = 0.005) -> NullActuator:
    """The actuator a specification names.

    Parameters
    ----------
    spec : str
        ``udp://HOST:PORT``, ``serial:DEVICE``, ``qcar``, ``sim`` or ``null``.
    setup : Setup, optional
        The plant of ``sim`` (the paper's by default).
    dt : float
        Window length [s] (``qcar``'s rate, ``sim``'s hold time).

    Returns
    -------
    NullActuator
        An actuator (all derive from :class:`NullActuator`).

    Raises
    ------
    ActuatorError
        For an unknown or malformed specification, or a missing optional library.

    Examples
    --------
    >>> open_actuator("null").name
    'null'
    """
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

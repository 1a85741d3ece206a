"""Fixtures of the runtime tests: an actuator that records, event chunks (the recorded run is in tests/conftest.py)."""

import pytest

from ebvs_cert.runtime.actuators import NullActuator


class Recorder(NullActuator):
    """Keeps every command as (seq, t_us, u, flags)."""

    def __init__(self):
        super().__init__()
        self.commands = []

    def send(self, seq, t_us, u, flags=0):
        super().send(seq, t_us, u, flags)
        self.commands.append((seq, t_us, u, flags))


@pytest.fixture
def recorder():
    """A factory of :class:`Recorder` actuators."""
    return Recorder


@pytest.fixture
def chunks():
    """Split events into chunks of n."""

    def split(ev, n=20000):
        for i in range(0, len(ev), n):
            yield ev[i:i + n]

    return split

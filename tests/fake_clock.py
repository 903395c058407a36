"""Simulated time for the hardware tests: no test depends on the wall clock."""


class FakeClock:
    """Simulated time: ``sleep`` advances ``clock``."""

    def __init__(self):
        self.now = 0.0

    def clock(self):
        return self.now

    def sleep(self, dt):
        assert dt > 0
        self.now += dt

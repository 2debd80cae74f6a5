"""hil.deadline.sleep_then_spin: asleep until the spin margin, then spinning to the instant."""

from __future__ import annotations

from hil.deadline import sleep_then_spin


class Clock:
    def __init__(self, t: int, read_ns: int = 10):
        self.t, self.read_ns, self.reads, self.sleeps = t, read_ns, 0, []

    def now(self) -> int:
        self.reads += 1
        self.t += self.read_ns
        return self.t

    def sleep(self, s: float) -> None:
        self.sleeps.append(round(s * 1e9))
        self.t += round(s * 1e9) + 7_000  # wakes 7 µs late, inside the margin


def test_sleeps_to_the_margin_then_spins_to_the_instant():
    c = Clock(0)
    end = sleep_then_spin(1_000_000, 200_000, 0, now_ns=c.now, sleep=c.sleep)
    assert c.sleeps == [800_000]  # from the reading given, to 200 µs before the instant
    assert 1_000_000 <= end < 1_000_000 + c.read_ns


def test_inside_the_margin_it_only_spins():
    c = Clock(900_000)
    end = sleep_then_spin(1_000_000, 200_000, 900_000, now_ns=c.now, sleep=c.sleep)
    assert c.sleeps == [] and 1_000_000 <= end < 1_000_000 + c.read_ns


def test_a_passed_instant_returns_the_reading_given_without_reading_again():
    c = Clock(2_000_000)
    assert sleep_then_spin(1_000_000, 200_000, 2_000_000, now_ns=c.now, sleep=c.sleep) == 2_000_000
    assert c.reads == 0 and c.sleeps == []

"""ClockMap recovers a simulated offset and drift under jitter, stalls and outliers.

Stated bounds (docs/pawlink.md): after 60 s of 43 Hz messages with exponential transport
delay (mean 0.4 ms), 2 % outliers of +5..50 ms and one 3 s stall, the mapped time of a sample is
within 100 us of its true host time, the drift within 1 ppm and the reported jitter within a
factor 2 of the delay's spread.
"""
import random

import pytest

from tools.pawlink.clock import ClockMap

OFFSET_S = 1_765_000_000.25
RATE_HZ = 43.0


def simulate(drift_ppm, seconds, seed, outliers=0.02, stall=None, mean_delay_s=4e-4):
    rnd = random.Random(seed)
    clock = ClockMap()
    t_dev = 3_000_000_000                       # device counter well past its start
    truth = []
    for k in range(int(seconds * RATE_HZ)):
        d = t_dev + int(k * 1e6 / RATE_HZ)
        true_host = OFFSET_S + (d * 1e-6) * (1 + drift_ppm * 1e-6)
        delay = rnd.expovariate(1 / mean_delay_s)
        if rnd.random() < outliers:
            delay += rnd.uniform(5e-3, 50e-3)
        if stall and stall[0] <= k / RATE_HZ < stall[1]:
            delay += stall[1] - k / RATE_HZ         # everything waits for the stall's end
        clock.update(d, true_host + delay)
        truth.append((d, true_host))
    return clock, truth


@pytest.mark.parametrize("drift_ppm", [-120.0, 0.0, 35.0, 250.0])
def test_offset_and_drift_recovered_within_bounds(drift_ppm):
    clock, truth = simulate(drift_ppm, 60, seed=int(drift_ppm) + 1000, stall=(20.0, 23.0))
    errors = [abs(clock.to_host(d) - h) for d, h in truth[-43 * 20:]]
    assert max(errors) < 100e-6
    assert clock.drift_ppm == pytest.approx(drift_ppm, abs=1.0)
    assert 0.2e3 < clock.jitter_us < 0.8e3                  # exp(0.4 ms): MAD*1.4826 ~ 0.43 ms
    d_last = truth[-1][0]
    assert clock.offset == pytest.approx(truth[-1][1] - d_last * 1e-6, abs=100e-6)


def test_tracks_a_drift_change_within_one_window():
    clock, _ = simulate(50.0, 40, seed=3)
    # continue with a new drift (warmed crystal): feed on from where the first run ended
    rnd = random.Random(4)
    d0 = 3_000_000_000 + int(40 * 1e6)
    h0 = OFFSET_S + d0 * 1e-6 * (1 + 50e-6)
    for k in range(int(80 * RATE_HZ)):
        d = d0 + int(k * 1e6 / RATE_HZ)
        h = h0 + (d - d0) * 1e-6 * (1 + 20e-6)
        clock.update(d, h + rnd.expovariate(1 / 4e-4))
    assert clock.drift_ppm == pytest.approx(20.0, abs=1.5)
    assert abs(clock.to_host(d) - h) < 100e-6


def test_first_samples_give_a_usable_offset():
    clock = ClockMap()
    with pytest.raises(ValueError, match="before any update"):
        clock.to_host(0)
    clock.update(1_000_000, 500.010)
    clock.update(1_023_256, 500.0331)
    assert clock.to_host(1_000_000) == pytest.approx(500.010, abs=2e-3)
    clock.reset()
    assert not clock.ready


def _feed(clock, seconds, start_s=0.0, delay=lambda t: 2e-4, drift_ppm=30.0):
    """43 Hz arrivals from device second start_s on; returns the last (device_us, true host)."""
    for k in range(int(seconds * RATE_HZ)):
        t = start_s + k / RATE_HZ
        d = 3_000_000_000 + int(t * 1e6)
        true_host = OFFSET_S + d * 1e-6 * (1 + drift_ppm * 1e-6)
        clock.update(d, true_host + delay(t))
    return d, true_host


def test_a_stall_in_the_open_bucket_leaves_the_fit_alone():
    """Arrivals held up 300 ms at the start of a bucket: their minimum is no minimum yet."""
    clock = ClockMap()
    _feed(clock, 20.03)                 # through t = 20.0 s, the first arrival of bucket 10
    before = (clock.drift_ppm, clock.to_host(3_000_000_000 + 20_000_000))
    t0 = 861 / RATE_HZ
    d, h = _feed(clock, 0.5, start_s=t0, delay=lambda t: 0.3 + (t0 + 0.5 - t))   # the stall
    assert (clock.drift_ppm, clock.to_host(3_000_000_000 + 20_000_000)) == before
    assert clock.drift_ppm == pytest.approx(30.0, abs=1.0)
    assert abs(clock.to_host(d) - (h + 2e-4)) < 50e-6     # on the 0.2-ms minimum-delay path


def test_drift_is_zero_until_enough_buckets_are_closed():
    clock = ClockMap(bucket_s=2.0, min_buckets=3)
    _feed(clock, 5.9, drift_ppm=100.0)                  # buckets 0 and 1 closed, 2 open
    assert clock.drift_ppm == 0.0
    _feed(clock, 2.1, start_s=5.9, drift_ppm=100.0)     # bucket 2 closes
    assert clock.drift_ppm == pytest.approx(100.0, abs=2.0)


def test_an_implausible_drift_is_clamped_to_the_crystal_range():
    """2000 ppm between two clocks is no crystal: the slope stops at 500 ppm, and the offset
    is refitted under that slope."""
    clock = ClockMap(max_drift_ppm=500.0)
    d, h = _feed(clock, 30.0, drift_ppm=2000.0)
    assert clock.drift_ppm == pytest.approx(500.0)
    assert abs(clock.to_host(d) - h) < 30 * 1500e-6
    with pytest.raises(ValueError, match="min_buckets"):
        ClockMap(min_buckets=1)

"""The plain camera frame (force and audio only, no impact, status or collection): issue 13
asks for 1.2 ms mean under the central costs (docs/device_time.md "The plain frame").

Pinned at the figures reached (so a change that makes the 43 Hz path dearer fails here), the
target recorded as an expected failure where it is not reached (4.4: the force model alone is
0.91 ms of the 1.21)."""
from pathlib import Path

import pytest

from tools.benchmarks import firmware as bench

SHARED = Path(__file__).resolve().parents[2] / "shared"
pytestmark = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                reason="../shared/reference_models is absent")

# device-ms ceiling of the plain frames' mean, 10 device-s of walk, central costs
REACHED = {"4.4": 1.215, "5.0": 1.125}


def _plain_mean_ms(profile):
    busy, kind, _, dropped, audio = bench.frame_costs(profile, 10, "central")
    plain = busy[kind == "plain"]
    assert len(plain) >= 300 and dropped == 0 and audio == 0
    return plain.mean() / 1e3


@pytest.mark.parametrize("profile", sorted(REACHED))
def test_the_plain_frame_stays_at_the_figure_reached(profile):
    mean = _plain_mean_ms(profile)
    assert mean <= REACHED[profile], mean
    if profile == "5.0":
        assert mean <= 1.2       # issue 13's target, reached on 5.0


@pytest.mark.xfail(strict=True, reason="issue 13's target, not reached on 4.4: 1.209 ms central; "
                   "the detector's per-block call is ~0.12 ms a frame (docs/device_time.md)")
def test_the_plain_frame_is_within_1_2_ms_on_4_4():
    assert _plain_mean_ms("4.4") <= 1.2

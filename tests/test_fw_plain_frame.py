"""The plain camera frame (force and audio only, no impact, status or collection): issue 13
asks for 1.2 ms mean under the central costs (docs/device_time.md "The plain frame"). That
target and its figures are the PIXEL force model's (models/pixels: 45x30 image input), staged
here explicitly; the shipped force model is the tile-flow one (models/force.*), whose plain
frame is pinned on its own below (no target of issue 13 is set for it).

Reached on every profile: 4.4 1.152 ms, 5.0 1.045 ms over these 10 device-s (at 6b0cb89 with
the detector's one-norm levels and its refractory units without a ulab call; 1.211 / 1.113
over 20 device-s before them). Pinned at the figures reached, so a change that makes the
43 Hz path dearer fails here."""
from pathlib import Path

import pytest

from tests.pixel_models import pixel_models
from tools.benchmarks import firmware as bench
from tools.benchmarks import tile_flow

SHARED = Path(__file__).resolve().parents[2] / "shared"
pytestmark = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                reason="../shared/reference_models is absent")

TARGET_MS = 1.2         # issue 13's done-when, central costs
# device-ms ceiling of the plain frames' mean, 10 device-s of walk, central costs (at 724f404,
# with the call-state heap path charged: 1.181 / 1.078; the fresh-heap kinds net of the loop
# once: 1.187 / 1.087; at b979bd3, the audio callback, force.estimate, the detector's block,
# microphone._detect / _window and faults.clear with their state off the heap: 1.178 / 1.078;
# with the kinds at the firmware's call shapes, 2b9711e: 1.176 / 1.077)
REACHED = {"4.4": 1.183, "5.0": 1.083}


# the shipped tile-flow model (96-64-64-3 MLP on the tile displacements of a 60x40 area
# frame, board/lib/tile_flow.py), measured at 1e4813f: 1.654 / 1.800 ms (helper A's
# tools.benchmarks.tile_flow with the fixture model of the same shape: 1.66 / 1.80); the
# reference's frames (taking, prepare) are classed apart, as tools.benchmarks.tile_flow does
REACHED_TILE_FLOW = {"4.4": 1.66, "5.0": 1.81}


def _plain_mean_ms(profile, models=None, marked=()):
    busy, kind, _, dropped, audio = bench.frame_costs(profile, 10, "central", models=models,
                                                      marked=marked)
    plain = busy[kind == "plain"]
    assert len(plain) >= 300 and dropped == 0 and audio == 0
    return plain.mean() / 1e3


@pytest.mark.parametrize("profile", sorted(REACHED))
def test_the_plain_frame_is_within_1_2_ms_and_stays_at_the_figure_reached(tmp_path, profile):
    mean = _plain_mean_ms(profile, models=pixel_models(str(tmp_path / "models")))
    assert mean <= REACHED[profile] < TARGET_MS, mean


@pytest.mark.parametrize("profile", sorted(REACHED_TILE_FLOW))
def test_the_shipped_tile_flow_plain_frame_stays_at_the_figure_reached(profile):
    mean = _plain_mean_ms(profile, marked=tile_flow.MARKED)
    assert mean <= REACHED_TILE_FLOW[profile], mean

"""The tare over several swings (tare v2, docs/tare.md) through the whole firmware under the
emulator, with the shipped tile-flow model (K = 8 reference frames, ``input.reference.still``
10 DN), on 4.4 and 5.0:

- walks whose swings are all shorter than the old host's 11 frames (seeds 3, 4 and 6 of
  ``virtual:walk``: the robot's host of the old firmware never sent a tare there and the boot
  reference, taken in stance, stayed) reach ``ready`` within three swings of
  ``tools.swing_tare.SwingTare`` (a tare early in every swing until a status says ready), and the
  force after it is as good as a clean reference's;
- a tare sent late in a swing, 3.5 frames before the touch-down: the take waits at the
  touch-down (the status asked for after it says ``waiting``), the next swing's tare resumes
  it, and the force is a clean reference's within a tolerance the old firmware's reference
  (the 8 frames after the request, most of them loaded) misses by far.

"A clean reference's" force is the same board code run on the host (``tile_flow_data``:
``board/lib/force.py``'s resize and ``board/lib/tile_flow.py`` through ``host_emulator.boardlib``,
TFLM on the model) with the reference made of K swing frames of the same walk, over the same
frames: the firmware's own take reproduces through it to 1e-5 N, so the comparison is of
references only. The old firmware's reference is computed the same way (its unchecked K
frames), not run (the old code is not in the tree).
"""
import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from tests.test_fw_tare_app import LOGGED
from tools import emulate
from tools.pawlink.protocol import P, request_frame

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
FRAME_US = 1e6 / 43
K = 8
PROFILES = ("4.4", "5.0")

pytestmark = pytest.mark.skipif(not (MODELS / "force.tflite").exists(),
                                reason="no models/force.tflite")


def _shipped():
    side = json.loads((MODELS / "force.json").read_text())
    assert side["input"]["kind"] == "tile_flow" and side["input"]["reference"]["frames"] == K
    return side


class Host:
    """The shipped model run on the host over frames of one walk (``virtual:walk``, unit 0,
    seed ``seed``) against a reference of K of its frames, by the board's code."""

    def __init__(self, seed):
        from tools.tflm_reference import TFLM
        from tools.virtual_paw.stimulus import make
        side = _shipped()
        s = side["output"]["scaling"]
        self.lo, self.hi = np.asarray(s["min"]), np.asarray(s["max"])
        self.tflm = TFLM((MODELS / side["model"]).read_bytes())
        self.src = make(unit=0, seed=seed)
        self.gait = self.src.gait

    def small(self, times):
        """The frames completed at device ``times`` (us: force messages' and the firmware's
        camera times, within a few us of the frame grid), shrunk as the firmware does."""
        from tools.train import tile_flow_data as tfd
        index = [int(round(t / FRAME_US)) for t in times]
        assert all(abs(int(i * FRAME_US) - t) < 1000 for i, t in zip(index, times)), times
        return tfd.shrink(np.stack([self.src.frame(i, int(i * FRAME_US)) for i in index]))

    def forces(self, times, ref_times):
        """(n, 3) N at ``times`` against the reference of the frames at ``ref_times``."""
        from tools.train import tile_flow_data as tfd
        assert len(ref_times) == K
        x = tfd.features(self.small(times), self.small(ref_times))
        return self.tflm.predict(x) * (self.hi - self.lo) + self.lo

    def swing_frames(self, times, after_us):
        """The first K of ``times`` after ``after_us`` with the foot in the air (no force)."""
        t = np.asarray([x for x in times if x > after_us], np.float64)
        poses, stance = self.gait.pose(t)
        return [int(x) for x in t[~stance][:K]]

    def mag_mae(self, times, est):
        truth = self.gait.pose(np.asarray(times, np.float64))[0][:, :3]
        return float(np.mean(np.abs(np.linalg.norm(est, axis=1)
                                    - np.linalg.norm(truth, axis=1))))


def _forces(rec, after_us):
    ms = [m for m in rec.of("force") if m.t_device_us > after_us]
    return [m.t_device_us for m in ms], np.array([[m.fx, m.fy, m.fz] for m in ms])


# seed: the walk's first swings (ms): 3: 160, 104, ...; 4: 167, 138, 197; 6: 71, 132, 197
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("seed", (3, 4, 6))
def test_short_swings_reach_ready_and_the_force_is_a_clean_references(profile, seed):
    """The host tares in every swing until ready (within three); no swing it used holds the
    old host's K + 3 frames; a take that needed more than one swing said ``waiting`` between.
    After ready, the firmware's |F| MAE is within 2.5 N of a clean reference's over the same
    frames. Measured with the gain-matched check at 1.7 DN (docs/tare.md) and the force model
    of 64ae265, 4.4 / 5.0 (clean): seed 3, 2 swings (the touch-down frame now left out),
    5.61 / 6.01 N (5.72); seed 4, 2 / 2 swings, 8.22 / 8.22 N (8.38 / 8.38); seed 6, 3 / 2
    swings, 6.75 / 7.25 N (6.85 / 7.25). With the plain 10 DN check on the same model:
    seed 3 in 1 swing, 4.58 / 5.72; seed 4, 9.98 / 7.48; seed 6, 6.60 / 6.66 N. The old
    firmware kept its boot reference on these walks (its host never found a swing long
    enough): 5.2 / 54.2 / 44.0 N over the same frames (4.4, an older model; seed 3 boots in
    a swing)."""
    result, rec, _ = emulate.run(profile, seconds=6.0, stimulus="virtual:walk,seed=%d" % seed,
                                 tare=K)
    assert result.error is None and result.summary["frames_dropped"] == 0
    t = rec.tare
    assert t.ready_us is not None and 1 <= len(t.sent) <= 3, emulate.tare_line(t)
    assert all(down - lift < (K + 3) * FRAME_US for _, (lift, down) in t.sent), t.sent
    refs = [m.reference for m in rec.of("status") if m.tares]
    assert set(refs) <= {"taking", "waiting", "ready"} and refs[-1] == "ready", refs
    assert ("waiting" in refs) == (len(t.sent) > 1), (refs, t.sent)
    host = Host(seed)
    times, est = _forces(rec, t.ready_us)
    assert len(times) > 180
    mae = host.mag_mae(times, est)
    every = [m.t_device_us for m in rec.of("force")]
    clean = host.mag_mae(times, host.forces(times, host.swing_frames(every, 0)))
    assert mae <= clean + 2.5, (mae, clean)


def _req(code, t_us):
    return (int(t_us), request_frame(code, 0)[0])


@pytest.mark.parametrize("profile", PROFILES)
def test_a_late_tare_waits_at_the_touch_down_and_resumes_in_the_next_swing(tmp_path, profile):
    """Walk seed 0: swings 0.709-1.030 s and 1.564-1.806 s. The tare 3.5 frames before the
    first touch-down: its take gets 3 still frames and waits at the touch-down's first frame
    (the gain-matched check at 1.7 DN admits no loaded frame here; the plain 10 DN check took
    the first two, |F| 23 and 52 N); the status asked for 3 frames after the touch-down says
    ``waiting``; the tare one frame after the next lift-off resumes it, and it completes in
    that swing (``ready``). |F| MAE after it, 4.4 / 5.0, measured with the force model of
    64ae265: 5.71 / 5.71 N against 5.75 N for a clean reference (K frames of the first swing),
    held within 0.5 N (the plain 10 DN check: 7.67 N against 5.70, +1.97 N); the old
    firmware's reference (the 8 frames after the request: 3 still, 5 loaded, 23-109 N) gives
    46.3 N."""
    host = Host(0)
    g = host.gait
    g.touchdowns(6e6)
    t0, stance = g.steps["t0"], g.steps["stance"]
    (l1, d1), (l2, d2) = [(t0[k] + stance[k], t0[k + 1]) for k in range(len(t0) - 1)
                          if t0[k] + stance[k] > 0.6e6][:2]
    flash = tmp_path / "flash"
    flash.mkdir()
    emulate.stage(str(flash))
    (flash / "main.py").write_text(LOGGED)      # prints REF <camera time> per frame taken
    rx = [_req(P.REQ_TARE, d1 - 3.5 * FRAME_US), _req(P.REQ_STATUS, d1 + 3 * FRAME_US),
          _req(P.REQ_TARE, l2 + FRAME_US), _req(P.REQ_STATUS, d2 + 2 * FRAME_US)]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        result, rec, _ = emulate.run(profile, seconds=4.0, flash=str(flash), rx=rx,
                                     stimulus="virtual:walk,seed=0")
    assert result.error is None
    taken = [int(x) for x in re.findall(r"^REF (\d+)", out.getvalue(), re.M)]
    status = rec.of("status")
    answer = [m for m in status if m.tares == 1][0]
    late = [x for x in taken if x > answer.t_device_us]
    assert len(late) == K, late
    before, stopped, resumed = ([x for x in late if x < d1], [x for x in late if d1 <= x < l2],
                                [x for x in late if x >= l2])
    assert before and resumed and max(resumed) < d2, (before, stopped, resumed)
    assert not stopped                          # no touch-down frame in the take
    waiting = [m for m in status if d1 < m.t_device_us < l2 and m.tares == 1]
    assert waiting and waiting[-1].reference == "waiting", [(m.reference, m.tares)
                                                            for m in status]
    ready = [m for m in status if m.t_device_us > max(late)]
    assert ready and all(m.reference == "ready" and m.tares == 2 for m in ready)
    times, est = _forces(rec, max(late))
    assert len(times) > 90
    # the firmware's take through the host: the same forces (the comparisons below are fair)
    assert np.abs(host.forces(times, late) - est).max() < 1e-3
    mae = host.mag_mae(times, est)
    every = [m.t_device_us for m in rec.of("force")]
    clean = host.mag_mae(times, host.forces(times, host.swing_frames(every, l1)))
    old_ref = [x for x in every if x > answer.t_device_us][:K]
    old = host.mag_mae(times, host.forces(times, old_ref))
    assert abs(mae - clean) <= 0.5, (mae, clean)
    assert old > clean + 30.0, (old, clean)             # the old firmware fails it by far

"""The loop's parts (board/lib/tasks, status, loader, camera, microphone, idle) one at a time:
the board's own modules on an emulated device, with the board's Faults, Link, AudioRing and
Detector; what the link sends is read back by the host decoder. The whole loop is
tests/test_fw_loop.py's and test_fw_hardening.py's; these pin what those runs leave open (the
exact texts, the boundaries of each rule)."""
import math
import os

import pytest

from host_emulator import boardlib, runtime, stimulus as stim
from tools.pawlink.decoder import decode_bytes

from tests.test_fw_collector import Port

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")
FRAME_US = 1e6 / 43


class Board:
    """The board's modules on one emulated device."""

    def __init__(self, profile="4.4", flash=BOARD, stimulus=None, **attrs):
        self.flash = flash
        # 2 device-minutes: a part stuck in a sleeping loop ends in TimeLimit, not a hang
        self.dev = runtime.Device(profile, stimulus=stimulus, seconds=120)
        for k, v in attrs.items():
            setattr(self.dev, k, v)
        runtime.set_device(self.dev)

    def __getattr__(self, name):
        mod = boardlib.load(name, flash=self.flash, device=self.dev)
        setattr(self, name, mod)
        return mod


class Parts:
    """Faults, tasks, link, camera, ring, detector, microphone, idle and status, wired as
    app.App wires them (without opening the camera or the microphone)."""

    def __init__(self, profile="4.4", block=512, blocks=8, flash=BOARD, stimulus=None,
                 **attrs):
        b = self.b = Board(profile, flash, stimulus, **attrs)
        self.F = b.faults
        self.faults = b.faults.Faults()
        self.tasks = b.tasks.Tasks(self.faults)
        self.port = Port()
        self.link = b.link.Link(self.port)
        self.camera = b.camera.Camera(self.faults)
        self.ring = b.audio_ring.AudioRing(blocks, block)
        self.detector = b.detector.Detector()
        self.mic = b.microphone.Microphone(self.ring, self.detector, self.faults)
        self.idle = b.idle.Idle(self.camera, self.mic, 1000000)
        self.mic.link, self.mic.idle = self.link, self.idle
        self.status = b.status.Status(self.link, self.faults, self.tasks, self.camera, self.mic,
                                      self.idle, 1000000, "power-on")

    def messages(self, kind):
        msgs, stats = decode_bytes(bytes(self.port.out))
        assert stats.incomplete == 0 and stats.skipped_bytes == 0
        return [m for m in msgs if m.kind == kind]

    def block(self, value=0, late_us=0):
        """One block into the ring, a block period after the last (``late_us`` later)."""
        ring = self.ring
        self.b.dev.wait_until(self.b.dev.now_us() + ring.block_us + late_us)
        ring.callback(bytes([value & 255, (value >> 8) & 255]) * ring.block)


# -- tasks ---------------------------------------------------------------------------------


def test_a_failing_task_is_counted_and_named_and_its_text_goes_a_period_after_it_stopped():
    p = Parts()
    T, F = p.b.tasks, p.F
    p.tasks.fail(T.T_FORCE, ValueError("x"))
    p.tasks.fail(T.T_FORCE, ValueError("y"))
    p.tasks.fail(T.T_AUDIO, OSError(5))
    assert p.tasks.errors == 3
    assert p.faults.bits == F.LOOP
    assert p.faults.text() == "audio: OSError 5; force: ValueError y"
    p.tasks.period()                    # both failed in this period: both texts stay
    assert p.faults.text() == "audio: OSError 5; force: ValueError y"
    p.tasks.fail(T.T_AUDIO, OSError(5))
    p.tasks.period()                    # force ran clean for a whole period: its text goes
    assert p.faults.text() == "audio: OSError 5" and p.faults.bits == F.LOOP
    p.tasks.period()
    assert p.faults.bits == 0 and p.faults.text() == ""
    assert p.tasks.errors == 4
    p.tasks.fail(T.T_CAMERA, RuntimeError("t"))
    p.tasks.period()
    assert p.faults.text() == "camera: RuntimeError t"
    p.tasks.period()                    # a period without a camera failure
    assert p.faults.bits == 0


@pytest.mark.parametrize("task", range(7))
def test_every_task_has_its_name_and_a_memoryerror_text_made_in_advance(task):
    p = Parts()
    T = p.b.tasks
    assert T.NAMES == ("camera", "force", "audio", "requests", "status", "hello", "loop")
    assert (T.T_CAMERA, T.T_FORCE, T.T_AUDIO, T.T_REQUESTS, T.T_STATUS, T.T_HELLO,
            T.T_LOOP) == (0, 1, 2, 3, 4, 5, 6)
    p.tasks.fail(task, MemoryError())
    assert p.faults.text() == T.NAMES[task] + ": MemoryError"
    assert T.MEMORY[task] == T.NAMES[task] + ": MemoryError"
    p.tasks.fail(task, KeyError("k"))
    assert p.faults.text() == T.NAMES[task] + ": KeyError 'k'"


def test_short_names_the_exception_type_and_its_text():
    T = Board().tasks
    assert T.short(ValueError("bad value")) == "ValueError bad value"
    assert T.short(RuntimeError()) == "RuntimeError "


# -- status: reset cause, watchdog, hello, status ------------------------------------------


@pytest.mark.parametrize("cause, text", [(0, "soft"), (1, "power-on"), (2, "hard"),
                                         (3, "watchdog"), (4, "deepsleep"), (9, "unknown")])
def test_the_reset_cause_is_named_as_the_hello_reports_it(cause, text):
    b = Board(reset_cause=cause)
    assert b.status.reset_cause() == text


def test_the_watchdog_is_off_at_zero_and_a_bad_timeout_is_a_watchdog_fault():
    p = Parts()
    S = p.b.status
    assert S.start_watchdog(0, p.faults) is None and p.faults.bits == 0
    assert S.start_watchdog(-5, p.faults) is None
    assert p.faults.bits == p.F.WATCHDOG
    assert p.faults.text() == "watchdog: ValueError WDT timeout too short"
    assert S.start_watchdog(2500, p.faults) is not None
    assert p.b.dev.watchdog[0] == 2496 * 1000


def test_a_watchdog_restart_is_reported_for_ten_status_periods():
    p = Parts()
    S = p.b.status
    S.restarted("power-on", p.faults)
    assert p.faults.bits == 0
    S.restarted("watchdog", p.faults)
    assert p.faults.text() == "restart: watchdog reset"
    st = S.Status(p.link, p.faults, p.tasks, p.camera, p.mic, p.idle, 1000000, "watchdog")
    p.idle.heap_free = 100000
    assert S.WATCHDOG_HELD == 10
    for k in range(10):
        assert p.faults.bits & p.F.WATCHDOG, k
        st.report(p.b.dev.now_us())
    assert not p.faults.bits & p.F.WATCHDOG
    st = S.Status(p.link, p.faults, p.tasks, p.camera, p.mic, p.idle, 1000000, "hard")
    p.faults.set(p.F.WATCHDOG, "watchdog: kept")
    st.report(p.b.dev.now_us())         # no restart to hold: another WATCHDOG text stays
    assert p.faults.text() == "watchdog: kept"


def test_the_hello_names_version_release_models_labels_and_cause():
    p = Parts()
    p.status.hashes = {"force": "ab" * 32}
    p.status.hello()
    (h,) = p.messages("hello")
    assert h.fw_version == p.b.status.FW_VERSION == "1.1.0"
    assert h.profile == "4.4.2 tf"
    assert h.models == {"force": "ab" * 32}
    assert h.labels == ["gravel", "concrete", "leaves", "snow", "sand", "grass"]
    assert h.reset_cause == "power-on"


def test_a_hello_that_cannot_be_sent_goes_out_without_labels_and_models():
    p = Parts()
    p.status.labels = ("x" * 60,) * 8   # past the link's 256-byte buffer
    p.status.hello()
    (h,) = p.messages("hello")
    assert h.fw_version == "1.1.0" and h.profile == "" and h.models == {} and h.labels == []
    assert h.reset_cause == "power-on"
    assert p.tasks.errors == 1 and p.faults.text().startswith("hello: ValueError ")


def test_the_status_counts_fps_heap_and_the_parts_counters():
    p = Parts()
    dev = p.b.dev
    st = p.status
    p.camera.frames, p.camera.dropped = 86, 3
    p.mic.dropped = 2
    p.idle.heap_free = 16 * 1024          # at the mark: no HEAP fault
    dev.wait_until(st.t + 2000000)
    p.idle.t_gc = dev.now_us()
    st.send(dev.now_us())
    (s,) = p.messages("status")
    assert s.fps == pytest.approx(43.0) and s.frames == 86 and s.frames_dropped == 3
    assert s.audio_dropped == 2 and s.heap_free == 16 * 1024 and s.faults == 0
    assert s.loop_errors == 0 and s.audio_blocks == 0 and s.impacts == 0
    p.camera.frames = 86 + 43
    dev.wait_until(st.t + 1000000)
    p.idle.t_gc = dev.now_us()
    st.send(dev.now_us())               # 43 more frames in a second
    assert p.messages("status")[-1].fps == pytest.approx(43.0)
    p.idle.heap_free = 16 * 1024 - 1
    st.send(dev.now_us())               # no time since the last: fps 0
    s = p.messages("status")[-1]
    assert s.fps == 0.0
    assert s.faults == p.F.HEAP and s.fault_text == "heap: 16383 B free"
    p.idle.heap_free = 16 * 1024
    st.send(dev.now_us())
    assert p.messages("status")[-1].faults == 0


@pytest.mark.parametrize("behind_us, collects", [(2000000, True), (1999999, False)])
def test_the_status_collects_the_heap_when_no_idle_slot_came_for_two_periods(behind_us,
                                                                             collects):
    p = Parts()
    dev = p.b.dev
    dev.wait_until(3000000)
    now = dev.now_us()
    p.idle.t_gc = now - behind_us
    p.idle.heap_free = 0
    p.status.report(now)
    assert (p.idle.t_gc != now - behind_us) == collects
    assert (p.idle.heap_free > 0) == collects


def test_a_failing_status_is_replaced_by_the_counters_and_faults_alone():
    p = Parts()
    p.camera.frames = 5

    def boom():
        raise KeyError("x")
    p.mic.check = boom
    now = p.b.dev.now_us() + 1000
    p.status.send(now)
    (s,) = p.messages("status")
    assert s.frames == 5 and s.loop_errors == 1 and s.faults == p.F.LOOP
    assert s.fault_text == "status: KeyError 'x'"
    assert p.status.t == now
    assert p.idle._busy == p.camera.frames        # no idle collection after it


# -- loader ----------------------------------------------------------------------------------


class _Folder:
    """A models folder whose name cannot be made (an exception no sidecar check expects)."""

    def __str__(self):
        raise TypeError("no name")


def test_an_unexpected_exception_while_loading_names_the_file_and_the_exception():
    p = Parts()
    est, model = p.b.loader.load("force", p.F.FORCE_MODEL, _Folder(), p.ring, p.faults)
    assert est is None and model is None
    assert p.faults.bits == p.F.FORCE_MODEL
    assert p.faults.text() == "force.json: TypeError no name"


@pytest.mark.parametrize("pixels", [False, True])
def test_the_loader_gives_each_task_its_estimator_and_model(tmp_path, pixels):
    # the shipped force model is the tile-flow one (TileFlowEstimator); the pixel model of
    # models/pixels gets the image estimator (ForceEstimator)
    from tools import emulate
    from tests.pixel_models import stage_pixels
    flash, _ = (stage_pixels if pixels else emulate.stage)(str(tmp_path / "flash"))
    p = Parts(flash=flash)
    models = "models"
    est, model = p.b.loader.load("force", p.F.FORCE_MODEL, models, p.ring, p.faults)
    assert p.faults.text() == ""
    want = p.b.force.ForceEstimator if pixels else p.b.tile_flow.TileFlowEstimator
    assert type(est) is want and est.model is model
    assert len(model.sha256) == 64
    est, model = p.b.loader.load("terrain", p.F.TERRAIN_MODEL, models, p.ring, p.faults)
    assert isinstance(est, p.b.terrain.TerrainTask) and est.ring is p.ring
    assert est.model is model and len(est.labels) >= 2
    assert p.faults.bits == 0


class _Net:
    """Stands in for OpenMV's ``ml.Model`` (5.0): tensor shapes and dtypes only."""

    def __init__(self, dtype_in, dtype_out):
        self.input_shape = [(1, 13)]
        self.output_shape = [(1, 2, 3)]
        self.input_dtype = [dtype_in]
        self.output_dtype = [dtype_out]


class _Model:
    def __init__(self, net):
        self.net = net


@pytest.mark.parametrize("dtypes, floats", [(("f", "f"), True), (("h", "f"), False),
                                            (("f", "h"), False), (("b", "f"), False),
                                            (("f", "B"), False)])
def test_ml_tensors_of_int8_uint8_or_int16_are_not_float(dtypes, floats):
    b = Board("5.0")
    assert b.backend.GENERATION == "ml"
    got = b.loader.model_tensors(_Model(_Net(*dtypes)))
    assert got == ((1, 13), 6, floats)


class _TfNet:
    """Stands in for OpenMV's ``tf`` model object (4.4): output size and datatypes only."""

    def __init__(self, dtype_in, dtype_out):
        self.dtypes = dtype_in, dtype_out

    def output_height(self):
        return 2

    def output_width(self):
        return 3

    def output_channels(self):
        return 4

    def input_datatype(self):
        return self.dtypes[0]

    def output_datatype(self):
        return self.dtypes[1]


@pytest.mark.parametrize("dtypes, floats", [(("float32", "float32"), True),
                                            (("uint8", "float32"), False),
                                            (("float32", "int8"), False)])
def test_tf_outputs_are_height_times_width_times_channels_and_int8_uint8_not_float(dtypes,
                                                                                     floats):
    b = Board("4.4")
    assert b.backend.GENERATION == "tf"
    model = _Model(_TfNet(*dtypes))
    model.input_shape = (30, 45, 1)
    assert b.loader.model_tensors(model) == ((30, 45, 1), 24, floats)


# -- camera ----------------------------------------------------------------------------------


def _camera(**attrs):
    p = Parts(**attrs)
    assert p.camera.open()
    assert p.camera.settle(lambda: None)
    return p


def test_the_settled_camera_knows_its_period_and_counts_every_dropped_frame():
    p = _camera()
    cam, dev = p.camera, p.b.dev
    assert abs(cam.period - FRAME_US) < 50
    assert cam.last_frame is not None and cam.frames == 0 and cam.dropped == 0
    assert cam.capture() is not None and cam.frames == 1 and cam.dropped == 0
    for m in (1, 2, 3, 10):
        before = cam.dropped
        dev.charge((m + 0.4) * FRAME_US)
        t = dev.now_us()
        cam.capture()                   # the newest buffered frame, at once
        assert dev.now_us() - t < 1000
        assert cam.dropped - before == m - 1, m
        cam.capture()                   # waits for the next one: nothing more dropped
        assert cam.dropped - before == m - 1, m
    assert cam.dropped == dev.stats["frames_dropped"] == 0 + 1 + 2 + 9
    assert cam.frames == 9


def test_a_buffered_frame_is_timed_on_the_grid_and_a_waited_one_by_its_return():
    p = _camera()
    cam, dev = p.camera, p.b.dev
    cam.capture()
    t0 = cam.last_frame
    assert abs(t0 - dev.now_us()) < 5       # waited: its own return time
    dev.charge(1.5 * FRAME_US)
    cam.capture()                           # buffered: the frame completed one period on
    assert abs(cam.last_frame - (t0 + cam.period)) < 5
    assert dev.now_us() - cam.last_frame > 0.4 * FRAME_US
    cam.capture()
    assert abs(cam.last_frame - dev.now_us()) < 5 and cam.dropped == 0


def test_an_absent_camera_is_a_fault_and_capture_paces_the_loop():
    p = Parts(camera_fault="absent")
    assert not p.camera.open()
    assert p.faults.bits == p.F.CAMERA
    assert p.faults.text().startswith("camera: RuntimeError Failed to detect")
    t = p.b.dev.now_us()
    assert p.camera.capture() is None
    assert 10000 <= p.b.dev.now_us() - t < 11000
    assert p.camera.frames == 0


def test_a_failing_capture_is_retried_after_30_s_and_clears_its_fault():
    p = _camera()
    cam, dev = p.camera, p.b.dev
    cam.capture()
    dev.camera_fault = "timeout"
    assert cam.capture() is None
    assert p.faults.bits == p.F.CAMERA and "Frame capture has timed out" in p.faults.text()
    assert cam.last_frame is None
    t_fail = dev.now_us()
    dev.camera_fault = None
    t = dev.now_us()
    assert cam.capture() is None            # not yet: the loop paced, the camera left alone
    assert 10000 <= dev.now_us() - t < 11000 and p.faults.bits == p.F.CAMERA
    dev.wait_until(t_fail + p.b.camera.RETRY_MS * 1000 - 20000)
    assert cam.capture() is None
    dev.wait_until(t_fail + p.b.camera.RETRY_MS * 1000 + 1000)
    assert cam.capture() is not None
    assert p.faults.bits == 0 and cam.frames == 2
    assert cam.capture() is not None and cam.dropped == 0


# -- microphone ------------------------------------------------------------------------------


def test_samples_the_ring_overwrote_before_the_detector_read_them_are_lost_blocks():
    p = Parts(blocks=4)
    mic = p.mic
    mic.start()
    for _ in range(3):
        p.block()
    mic.work()
    assert mic.dropped == 0 and p.faults.bits == 0 and p.detector.onsets == 0
    for _ in range(6):                      # the detector fell 6 blocks behind a 4-block ring
        p.block()
    mic.work()
    # unread: 6 blocks; the slot the next callback fills is lost too: 3 of them
    assert mic.dropped == 3
    assert p.faults.bits == p.F.AUDIO_OVERRUN and p.faults.text() == "audio: ring overrun"
    assert mic._next == 9 * 512
    mic.work()                              # nothing new: nothing to do
    assert mic.dropped == 3
    for _ in range(3):                      # 3 unread in a 4-block ring: the next slot is free
        p.block()
    mic.work()
    assert mic.dropped == 3 and mic._next == 12 * 512
    for _ in range(4):                      # 4 unread: the oldest is in the slot filled next
        p.block()
    mic.work()
    assert mic.dropped == 4 and mic._next == 16 * 512


def test_the_microphone_check_counts_lost_blocks_and_faults_silence_and_failed_callbacks():
    p = Parts(blocks=4)
    mic, F, dev, ring = p.mic, p.F, p.b.dev, p.ring
    mic.check()                             # not streaming: nothing to check
    assert p.faults.bits == 0
    assert mic.open()
    mic.start()
    mic.check()                             # none since the start
    assert p.faults.bits == F.MICROPHONE and p.faults.text() == "microphone: no audio"
    dev.wait_until(dev.now_us() + 100000)   # blocks come in
    mic.check()
    assert p.faults.bits == 0 and mic.dropped == 0
    mic.check()                             # none since the last check
    assert p.faults.bits == F.MICROPHONE and p.faults.text() == "microphone: no audio"
    dev.wait_until(dev.now_us() + 100000)
    mic.check()
    assert p.faults.bits == 0
    dev.charge(5 * ring.block_us)           # no callback runs: the driver loses blocks
    dev.wait_until(dev.now_us() + 3 * ring.block_us)
    lost = dev.stats["callbacks_dropped"]
    assert lost >= 3 and ring.dropped == lost
    mic.check()
    assert mic.dropped == lost
    assert p.faults.bits == F.AUDIO_OVERRUN
    assert p.faults.text() == "audio: %d blocks lost" % lost
    dev.wait_until(dev.now_us() + 100000)
    mic.check()                             # nothing lost since: the fault clears
    assert p.faults.bits == 0 and mic.dropped == lost
    ring.callback(bytes(10))                # a block of the wrong length
    mic.check()
    assert p.faults.bits == F.MICROPHONE
    assert p.faults.text() == "microphone: 1 failed callbacks"


def test_an_impact_starts_a_window_and_its_result_goes_out_as_a_terrain_message():
    p = Parts(blocks=8)
    mic = p.mic

    class Window:                           # a terrain task that is done a block later
        start, begun, steps = -1, [], 0

        def begin(self, onset):
            self.begun.append(onset)
            self.start = onset

        def step(self):
            self.steps += 1
            if self.start >= 0 and self.steps > len(self.begun) + 1:
                self.start = -1
                return 1000, 2, [0.1, 0.2, 0.7]
            return None
    mic.terrain = w = Window()
    mic.start()
    p.block(0)
    mic.work()
    assert w.begun == [] and w.steps == 1
    p.block(30000)
    mic.work()
    assert len(w.begun) == 1 and w.begun[0] >= 512
    assert p.idle._busy == p.camera.frames  # the window was worked on in this interval
    p.block(30000)
    mic.work()
    (t,) = p.messages("terrain")
    assert t.label_index == 2 and [round(x, 3) for x in t.probs] == [0.1, 0.2, 0.7]
    mic.give_up()
    assert w.start == -1


# -- idle ------------------------------------------------------------------------------------


def test_a_collection_fits_only_before_the_next_frame_and_the_block_after_next():
    p = Parts(blocks=8)
    idle, dev = p.idle, p.b.dev
    now = dev.now_us() + 100000
    assert idle.fits(now + 1000 + idle._gc_us, now)         # no audio: the frame alone
    assert not idle.fits(now + 999 + idle._gc_us, now)
    idle._gc_us = 5000
    assert idle.fits(now + 6000, now) and not idle.fits(now + 5999, now)
    idle.mark()
    assert not idle.fits(now + 6000, now)                   # a status in this interval
    p.camera.frames += 1
    assert idle.fits(now + 6000, now)
    assert p.mic.open()
    assert not idle.fits(now + 6000, now) or p.ring.written > 0
    p.block()
    n = p.ring.written
    arrival = p.ring.arrival(n - 1)
    end = arrival + 2 * p.ring.block_us                     # the block after next
    assert idle.fits(end + 6000, end - 6001)
    assert not idle.fits(end + 6000, end - 6000)


def test_the_idle_step_sleeps_to_the_guard_before_the_next_frame_and_collects_once():
    p = _camera()
    idle, cam, dev = p.idle, p.camera, p.b.dev
    cam.capture()
    t_frame = cam.last_frame
    idle.t_gc = t_gc = dev.now_us()                         # collected just now
    idle.idle()
    assert dev.now_us() == pytest.approx(t_frame + cam.period - p.b.idle.GUARD_US, abs=1000)
    assert idle.t_gc == t_gc
    cam.capture()
    idle.t_gc = dev.now_us() - 1000000                      # a second ago: collect now
    t = dev.now_us()
    idle.idle()
    assert idle.t_gc > t and idle.heap_free > 0
    assert dev.now_us() < cam.last_frame + cam.period - p.b.idle.GUARD_US + 1000
    assert math.isfinite(idle._gc_us) and idle._gc_us >= 0


def test_settling_takes_100_ms_and_takes_no_buffered_frame_for_the_period():
    p = Parts()
    cam, dev = p.camera, p.b.dev
    assert cam.open()
    dev.charge(2.5 * FRAME_US)              # as the microphone's start does: frames buffered
    t0 = dev.now_us()
    assert cam.settle(lambda: None)
    assert dev.now_us() - t0 >= p.b.camera.SETTLE_MS * 1000
    assert abs(cam.period - FRAME_US) < 50
    assert cam._late == 2 * cam.period - cam.period // 2


def test_a_camera_that_fails_while_settling_is_left_alone():
    p = Parts()
    cam, dev = p.camera, p.b.dev
    assert cam.open()
    dev.camera_fault = "timeout"
    assert not cam.settle(lambda: None)
    assert cam.sensor is None
    text = p.faults.text()
    assert p.faults.bits == p.F.CAMERA and "Frame capture has timed out" in text
    dev.camera_fault = None
    dev.wait_until(dev.now_us() + 40_000_000)      # past any retry time: still left alone
    for _ in range(3):
        t = dev.now_us()
        assert cam.capture() is None
        assert 10000 <= dev.now_us() - t < 11000
    assert p.faults.text() == text and cam.frames == 0


def test_a_snapshot_called_just_before_its_frame_is_a_fresh_frame_on_time():
    p = _camera()
    cam, dev = p.camera, p.b.dev
    cam.capture()
    last = cam.last_frame
    dev.wait_until(last + cam.period - 600)         # 0.6 ms before the next frame
    t = dev.now_us()
    cam.capture()
    assert dev.now_us() - t < p.b.camera.WAITED_US  # did not wait long enough to tell
    assert abs(cam.last_frame - dev.now_us()) < 5   # yet fresh: timed by its return
    assert abs(cam.last_frame - (last + cam.period)) < 50 and cam.dropped == 0



def _terrain(tmp_path, **kw):
    """Parts on a staged flash with the terrain task loaded (``p.terrain``)."""
    from tools import emulate
    flash, _ = emulate.stage(str(tmp_path))
    p = Parts(flash=flash, **kw)
    p.terrain, _ = p.b.loader.load("terrain", p.F.TERRAIN_MODEL, "models", p.ring, p.faults)
    assert p.terrain is not None, p.faults.text()
    return p


def test_before_the_first_collection_the_heap_counts_as_nothing_free():
    p = Parts()
    p.status.send(p.b.dev.now_us() + 1000)
    (s,) = p.messages("status")
    assert s.heap_free == 0 and s.faults == p.F.HEAP and s.fault_text == "heap: 0 B free"


def test_no_collection_fits_while_a_window_is_pending_even_one_from_sample_0(tmp_path):
    p = _terrain(tmp_path)
    p.mic.terrain = p.terrain
    now = p.b.dev.now_us() + 100000
    assert p.idle.fits(now + 100000, now)
    p.terrain.begin(10)                     # an onset within pre_trigger: the window starts at 0
    assert p.terrain.start == 0
    assert not p.idle.fits(now + 100000, now)
    p.mic.give_up()                         # after a failure: the window is dropped
    assert p.terrain.start == -1 and p.idle.fits(now + 100000, now)
    p.mic.terrain = None
    p.mic.give_up()                         # no terrain task: nothing to drop


def test_a_collection_that_does_not_fit_yet_waits_for_the_next_block_in_the_interval():
    # 4.6: 16 ms blocks. A 17 ms collection fits before the next frame only right after a
    # block came in (it must end before the block after next): the idle step wakes for it.
    p = Parts("4.6", block=256, blocks=16)
    cam, mic, ring, idle, dev = p.camera, p.mic, p.ring, p.idle, p.b.dev
    assert cam.open() and mic.open()
    assert cam.settle(mic.wait_block)
    mic.start()
    idle._gc_us = 17000
    for _ in range(200):                    # a frame whose last block came 14.5-15.5 ms before
        cam.capture()
        mic.work()
        age = dev.now_us() - ring.arrival(ring.written - 1)
        if 14500 <= age <= 15500:
            break
        dev.wait_until(cam.last_frame + cam.period - 3000)
    else:
        pytest.fail("no such frame")
    assert not idle.fits(cam.last_frame + cam.period - 1500, dev.now_us())
    idle.t_gc = dev.now_us() - 2000000
    t = dev.now_us()
    idle.idle()
    assert idle.t_gc > t                    # collected after the next block
    assert ring.arrival(ring.written - 1) > t


def test_a_microphone_that_never_delivers_a_block_is_a_fault():
    p = Parts()
    p.ring.handler = lambda pcm: None       # the ring never sees a block
    assert not p.mic.open()
    assert p.mic.audio is None
    assert p.faults.bits == p.F.MICROPHONE
    assert p.faults.text() == "microphone: OSError no audio block in 200 ms"


@pytest.mark.parametrize("profile, block", [("4.4", 512), ("4.6", 256), ("5.0", 256)])
def test_the_ring_holds_the_microphone_s_samples_unchanged_at_0_db(profile, block):
    p = Parts(profile, block=block, blocks=8, stimulus=stim.parse("virtual:walk,seed=3"))
    assert p.mic.open()
    p.b.dev.wait_until(p.b.dev.now_us() + 100000)
    ring = p.ring
    n = ring.written
    assert n >= 3 and len(ring.pcm) == 2 * block
    got = ring.window((n - 2) * block, block).tolist()
    first = p.b.dev.state["audio"].start_sample
    want = p.b.dev.stimulus.audio(first + (n - 2) * block, block).tolist()
    assert got == want

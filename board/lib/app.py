"""The firmware loop: force on every frame, terrain on every footstep, status every second.

    App().run()         # board/main.py

Each pass: snapshot (blocks until the next frame; scheduled audio callbacks run meanwhile)
-> force -> new audio blocks through the detector and the terrain task -> host requests ->
status when due. Whatever fails at start-up (config, a model, the camera, the microphone)
becomes a fault in the status message and the other task runs on; an exception in a pass is
counted (``loop_errors``), reported, and the next pass starts. See docs/firmware.md.
"""
import gc

from link import Link   # the heaviest module to compile: first, before the reserve below

# Start-up heap plan (docs/budget.md). Compiling modules from .py leaves small live objects
# (bytecode, names) scattered over the heap, so the big buffers App() makes (audio ring, MFCC
# tables, the 4.6 TFLM arenas) would find no hole and go on top of it all. This block, taken
# before the other imports, is given back just before those buffers are made: they then fill
# one unfragmented region instead.
_reserve = bytearray(16 * 1024)

import time  # noqa: E402 (after the reserve)

import omv  # noqa: E402

import audio_ring  # noqa: E402
import backend  # noqa: E402
import detector  # noqa: E402
import faults as F  # noqa: E402
import force  # noqa: E402
import paw_config  # noqa: E402
import protocol  # noqa: E402
import sidecar  # noqa: E402
import terrain  # noqa: E402

FW_VERSION = "1.0.0"
HEAP_LOW = 16 * 1024
FRAME_SLACK = 1.5           # an interval over 1.5 frame periods means frames were missed
CAMERA_RETRY_MS = 30000     # after a failed capture, try the camera again this much later
RUN_RING = 8                # audio ring blocks (32 ms each): 256 ms for the detector and MFCC
COLLECT_RING = 16           # 512 ms: collection mode sends clips of the newest 480 ms


def open_port(cfg, faults):
    """The configured port; USB_VCP (and a CONFIG fault) when the UART cannot be opened."""
    import pyb
    if cfg["link"] == "uart":
        try:
            return pyb.UART(cfg["uart"]["id"], cfg["uart"]["baud"])
        except (ValueError, OSError) as e:
            faults.set(F.CONFIG, "uart: " + _short(e))
    return pyb.USB_VCP()


def _short(e):
    return "%s %s" % (type(e).__name__, e)


class App:
    def __init__(self, config="/config.json", models="/models", port=None):
        self.faults = F.Faults()
        cfg, problem = paw_config.load(config)
        if problem:
            self.faults.set(F.CONFIG, problem)
        self.cfg = cfg
        self.link = Link(port if port is not None else open_port(cfg, self.faults))
        self.collecting = cfg["mode"] == "collect"
        tasks = cfg["tasks"]
        self.frames = 0
        self.frames_dropped = 0
        self.loop_errors = 0
        self.audio_dropped = 0
        self.hashes = {}
        self.labels = protocol.TERRAIN_LABELS
        self._period = 0
        self._last_frame = None
        self._waiting = False
        self._woken = False
        self._camera_retry = None
        self._errors_seen = 0
        self._dropped_seen = 0
        self._blocks_seen = 0
        self._missed = 0
        d = cfg["detector"]
        global _reserve
        _reserve = None                 # the start-up reserve: the buffers go in its place
        gc.collect()
        self.ring = audio_ring.AudioRing(COLLECT_RING if self.collecting else RUN_RING)
        self.detector = detector.Detector(d["ratio"], d["min_level"], d["refractory_ms"],
                                          d["floor_ms"])
        self._next_block = 0
        self.force = None
        self.terrain = None
        self.collector = None
        if self.collecting:
            import collect              # only this mode needs its code on the heap
            c = cfg["collect"]
            self.collector = collect.Collector(self.link, self.ring, c["frame"], c["audio"])
        else:
            if tasks["force"]:
                self.force = self._load("force", F.FORCE_MODEL, models)
            if tasks["terrain"]:
                self.terrain = self._load("terrain", F.TERRAIN_MODEL, models)
        self.ring.wake = self._wake
        self.sensor = self._open_camera() if (self.collecting or tasks["force"]) else None
        self.audio = self._open_microphone() if (self.collecting or tasks["terrain"]) else None
        self._t_status = time.ticks_us()
        self._frames_status = 0
        gc.collect()                    # start-up garbage (JSON, compile) before the loop

    # -- start-up ---------------------------------------------------------------------

    def _load(self, task, bit, models):
        try:
            contract = sidecar.read("%s/%s.json" % (models, task), task)
            model = backend.Model(contract)
        except (sidecar.SidecarError, backend.ModelError) as e:
            self.faults.set(bit, str(e))
            return None
        self.hashes[task] = model.sha256
        if task == "force":
            return force.ForceEstimator(contract, model)
        self.labels = contract["output"]["labels"]
        return terrain.TerrainTask(contract, model, self.ring)

    def _open_camera(self):
        try:
            import sensor
            sensor.reset()
            sensor.set_pixformat(sensor.GRAYSCALE)
            sensor.set_framesize(sensor.HQVGA)
            sensor.skip_frames(time=100)
        except (ImportError, RuntimeError, OSError) as e:
            self.faults.set(F.CAMERA, "camera: " + _short(e))
            return None
        return sensor

    def _open_microphone(self):
        try:
            import audio
            audio.init(channels=1, frequency=16000, gain_db=0, highpass=0.9883)
            audio.start_streaming(self.ring.callback)
        except (ImportError, OSError, RuntimeError, ValueError) as e:
            self.faults.set(F.MICROPHONE, "microphone: " + _short(e))
            return None
        self._audio_tms = time.ticks_ms()
        self._audio_ms = 0
        return audio

    # -- the loop -----------------------------------------------------------------------

    def run(self):
        self.hello()
        while True:
            try:
                self.step()
            except Exception as e:      # noqa: the loop must go on (KeyboardInterrupt passes)
                self.loop_errors += 1
                self.faults.set(F.LOOP, "loop: " + _short(e))
                time.sleep_ms(1)

    def step(self):
        img = self._snapshot()
        if img is not None:
            t = self._last_frame
            if self.collector is not None:
                self.collector.frame(t, self.frames, img)
            elif self.force is not None:
                fx, fy, fz = self.force.estimate(img)
                self.link.force(t, fx, fy, fz)
        self._audio_work()
        if self.collector is not None:
            self.collector.audio(time.ticks_us())
        self._requests()
        now = time.ticks_us()
        if time.ticks_diff(now, self._t_status) >= self.cfg["status_ms"] * 1000:
            self.status(now)

    def _snapshot(self):
        """The next frame, or None (no camera). While this waits, a completed terrain window
        may be finished (``_waiting``): the loop is then outside any link write."""
        self._waiting = True
        try:
            if self._woken:             # a window completed while the loop was busy
                self._woken = False
                self._audio_work(finish=True)
            if self.sensor is None or (self._camera_retry is not None and time.ticks_diff(
                    self._camera_retry, time.ticks_ms()) > 0):
                time.sleep_ms(10)       # no camera: pace the loop for the audio work
                return None
            return self._capture()
        finally:
            self._waiting = False

    def _capture(self):
        try:
            img = self.sensor.snapshot()
        except RuntimeError as e:
            # a failing capture blocks (3 s timeout): retry only now and then, audio goes on
            self.faults.set(F.CAMERA, "camera: " + _short(e))
            self._camera_retry = time.ticks_add(time.ticks_ms(), CAMERA_RETRY_MS)
            self._last_frame = None
            return None
        self._camera_retry = None
        now = time.ticks_us()
        if self.faults.bits & F.CAMERA:
            self.faults.clear(F.CAMERA)
        if self._last_frame is not None:
            dt = time.ticks_diff(now, self._last_frame)
            if self._period == 0 or dt < self._period:
                self._period = dt
            if dt > FRAME_SLACK * self._period:
                self.frames_dropped += (dt + self._period // 2) // self._period - 1
        self._last_frame = now
        self.frames += 1
        return img

    def _wake(self, _):
        """Scheduled by the ring when a pending terrain window is complete: finish it now if
        the loop is waiting for the camera, else just before the loop's next wait."""
        if self._waiting:
            self._audio_work(finish=True)
        else:
            self._woken = True

    def _audio_work(self, finish=False):
        ring, det = self.ring, self.detector
        if ring.written - self._next_block >= ring.blocks:
            lost = ring.written - self._next_block - ring.blocks + 1
            self.audio_dropped += lost
            self._next_block += lost
            self.faults.set(F.AUDIO_OVERRUN, "audio: ring overrun")
        while self._next_block < ring.written:
            n = self._next_block
            self._next_block += 1
            onset = det.process(ring.block(n), n * audio_ring.BLOCK)
            if onset >= 0 and self.terrain is not None and self.terrain.start < 0:
                self.terrain.begin(onset)
        if self.terrain is not None:
            result = self.terrain.step(self.terrain.mfcc.n_frames if finish else None)
            if result is not None:
                impact_t, label, probs = result
                self.link.terrain(time.ticks_us(), impact_t, label, probs)

    def _requests(self):
        req = self.link.poll_request()
        while req is not None:
            if req == protocol.REQ_HELLO:
                self.hello()
            elif req == protocol.REQ_STATUS:
                self.status(time.ticks_us())
            elif req == protocol.REQ_AUDIO_CLIP and self.collector is not None:
                self.collector.clip(time.ticks_us())
            req = self.link.poll_request()

    # -- messages -----------------------------------------------------------------------

    def hello(self):
        profile = "%s %s" % (omv.version_string(), backend.GENERATION)
        self.link.hello(time.ticks_us(), FW_VERSION, profile, self.hashes, self.labels)

    def status(self, now):
        gc.collect()
        dt = time.ticks_diff(now, self._t_status)
        fps = (self.frames - self._frames_status) * 1e6 / dt if dt > 0 else 0.0
        self._t_status = now
        self._frames_status = self.frames
        self._check_audio()
        if self.loop_errors == self._errors_seen:
            self.faults.clear(F.LOOP)
        self._errors_seen = self.loop_errors
        heap = gc.mem_free()
        if heap < HEAP_LOW:
            self.faults.set(F.HEAP, "heap: %d B free" % heap)
        else:
            self.faults.clear(F.HEAP)
        self.link.status(now, fps=fps, frames=self.frames, frames_dropped=self.frames_dropped,
                         audio_blocks=self.ring.written, audio_dropped=self.audio_dropped,
                         impacts=self.detector.onsets, heap_free=heap,
                         loop_errors=self.loop_errors, faults=self.faults.bits,
                         fault_text=self.faults.text(protocol.FAULT_TEXT_MAX))

    def _check_audio(self):
        """Count callbacks the firmware never delivered; fault on silence or loss."""
        if self.audio is None:
            return
        t = time.ticks_ms()
        self._audio_ms += time.ticks_diff(t, self._audio_tms)   # short steps: no ticks wrap
        self._audio_tms = t
        gap = self._audio_ms // 32 - 1 - self.ring.written      # blocks are exactly 32 ms
        if gap > self._missed:
            self.audio_dropped += gap - self._missed
            self._missed = gap
        if self.ring.written == self._blocks_seen:
            self.faults.set(F.MICROPHONE, "microphone: no audio")
        else:
            self.faults.clear(F.MICROPHONE)
        self._blocks_seen = self.ring.written
        if self.audio_dropped == self._dropped_seen:
            self.faults.clear(F.AUDIO_OVERRUN)
        elif not self.faults.bits & F.AUDIO_OVERRUN:
            self.faults.set(F.AUDIO_OVERRUN, "audio: %d blocks lost" % self.audio_dropped)
        self._dropped_seen = self.audio_dropped

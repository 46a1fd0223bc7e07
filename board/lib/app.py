"""The firmware loop: force on every frame, terrain on every footstep, status every second.

    App().run()         # board/main.py

Each pass: the camera's frame (``camera``: blocks until the next frame; up to 4.8.x scheduled
audio callbacks wait until it returns) -> the mode's frame work -> the mode's audio work
(``microphone``: new blocks through the detector and the terrain window) -> host requests ->
the status when due (``status``) -> idle until the next frame (``idle``: terrain blocks, heap
collection). The mode is chosen once, at start-up, and has one interface: ``frame(t_us,
index, img)``, ``listen()``, ``clip(t_us)`` and ``idles``; run mode (``RunMode``: force
messages) and collection mode (``collect.Collector``: raw frames and audio) fill it.

Whatever fails at start-up (config, a model, the camera, the microphone) becomes a fault in
the status message and the other task runs on. In the loop every task (camera, force, audio
and terrain, requests, status) runs in its own guard: an exception there, MemoryError
included, is counted and reported under the LOOP fault with the task's name (``tasks``), and
the other tasks of the pass still run, so a task failing on every pass starves none of them
and the status goes out on time. A hardware watchdog (``machine.WDT``, ``watchdog_ms``) is fed
once per pass: a board stuck anywhere resets and boots again, and its hello says why it
restarted. See docs/firmware.md.
"""
import gc

from link import Link   # the heaviest module to compile: first, before the reserve below
# the loop's parts (and what they import) too: compiled after the reserve, their small modules
# leave holes too small for the MFCC tables (the 4.4 unix port's peak was 25 kB higher); only
# the names the app uses (a module bound here is a global slot more on the board)
import status  # noqa: I001
from camera import Camera
from idle import Idle
from microphone import Microphone, RUN_BLOCK, SAMPLES_KWARG
from tasks import T_AUDIO, T_CAMERA, T_FORCE, T_LOOP, T_REQUESTS, Tasks, short

# Start-up heap plan (docs/budget.md). Compiling modules from .py leaves small live objects
# (bytecode, names) scattered over the heap, so the big buffers App() makes (audio ring, MFCC
# tables, the 4.6 TFLM arenas) would find no hole and go on top of it all. This block, taken
# before the other imports (after a collection: it takes the lowest hole that fits, below the
# compile garbage of the modules above), is given back just before those buffers are made:
# they then fill one unfragmented region instead.
gc.collect()
_reserve = bytearray(16 * 1024)

import time  # noqa: E402 (after the reserve)

import audio_ring  # noqa: E402
import backend  # noqa: E402
import detector  # noqa: E402
import faults as F  # noqa: E402
import loader  # noqa: E402
import paw_config  # noqa: E402
import protocol  # noqa: E402

RUN_RING = 4096         # audio ring samples in run mode: 256 ms for the detector and MFCC
COLLECT_RING = 8192     # 512 ms: collection mode sends clips of the newest 480 ms

ticks_us = time.ticks_us
ticks_diff = time.ticks_diff


def open_port(cfg, faults):
    """The configured port; USB_VCP (and a CONFIG fault) when the UART cannot be opened."""
    import pyb
    if cfg["link"] == "uart":
        try:
            return pyb.UART(cfg["uart"]["id"], cfg["uart"]["baud"])
        except Exception as e:          # ValueError, OSError, MemoryError...
            faults.set(F.CONFIG, "uart: " + short(e))
    return pyb.USB_VCP()


class RunMode:
    """Run mode: a force message for every frame (while the force model is loaded); the
    audio work is the microphone's."""
    idles = True

    def __init__(self, link, force, mic):
        self.link = link
        self.force = force
        self.listen = mic.work

    def frame(self, t_us, index, img):
        force = self.force
        if force is None:
            return
        fx, fy, fz = force.estimate(img)
        if (fx + fy + fz) * 0 != 0:     # inf or nan (or a sum past float range, 1e38 N)
            raise ValueError("output not finite")
        self.link.force(t_us, fx, fy, fz)

    def clip(self, t_us):
        """REQ_AUDIO_CLIP: collection mode's only."""


class App:
    def __init__(self, config="config.json", models="models", port=None):
        faults = self.faults = F.Faults()
        problem = backend.release_problem()
        if problem:                     # run anyway: most of it may work, the robot is told
            faults.set(F.FIRMWARE, problem)
        cfg, problem = paw_config.load(config)
        if problem:
            faults.set(F.CONFIG, problem)
        # the watchdog first: a start-up that hangs (a model, the camera) resets the board too
        self.wdt = status.start_watchdog(cfg["watchdog_ms"], faults)
        cause = status.reset_cause()
        status.restarted(cause, faults)
        link = self.link = Link(port if port is not None else open_port(cfg, faults))
        collecting = cfg["mode"] == "collect"
        run = cfg["tasks"]
        self.tasks = Tasks(faults)
        cam = self.camera = Camera(faults)
        d = cfg["detector"]
        global _reserve
        _reserve = None                 # the start-up reserve: the buffers go in its place
        gc.collect()
        # run mode: 16 ms blocks where the release can (the last block of a terrain window is
        # in RAM 16 ms sooner at worst); collection mode keeps 512 (its loop has no idle step,
        # and up to v4.7.x no callback runs in the snapshot and USB waits, which would outlast
        # two 16 ms blocks)
        block = RUN_BLOCK if SAMPLES_KWARG and not collecting else audio_ring.BLOCK
        ring = self.ring = audio_ring.AudioRing(
            (COLLECT_RING if collecting else RUN_RING) // block, block)
        self.detector = detector.Detector(d["ratio"], d["min_level"], d["refractory_ms"],
                                          d["floor_ms"], d["low_ratio"], d["lookback_ms"])
        mic = self.microphone = Microphone(ring, self.detector, faults)
        sched = self.idle = Idle(cam, mic, cfg["status_ms"] * 1000)
        mic.link, mic.idle = link, sched
        self.force = self.terrain = None
        hashes = {}
        labels = protocol.TERRAIN_LABELS
        if collecting:
            import collect              # only this mode needs its code on the heap
            c = cfg["collect"]
            self.mode = collect.Collector(link, ring, c["frame"], c["audio"], mic.work)
        else:
            if run["force"]:
                self.force, model = loader.load("force", F.FORCE_MODEL, models, ring, faults)
                if model is not None:
                    hashes["force"] = model.sha256
                self.feed()
            if run["terrain"]:
                self.terrain, model = loader.load("terrain", F.TERRAIN_MODEL, models, ring,
                                                  faults)
                if model is not None:
                    hashes["terrain"] = model.sha256
                    labels = self.terrain.labels
                self.feed()
            mic.terrain = self.terrain
            self.mode = RunMode(link, self.force, mic)
        # the camera's set-up first: after a format change its first snapshot skips a frame,
        # a wait of up to two periods (47 ms) during which no callback runs on 4.x, longer
        # than two 16 ms blocks; then the microphone, whose start waits for the first block;
        # then the camera's settling, whose frames run without a gap into the loop
        opened = (collecting or run["force"]) and cam.open()
        self.feed()
        if collecting or run["terrain"]:
            mic.open()
        self.feed()
        if opened:
            cam.settle(mic.wait_block)
        self.feed()
        st = self.status = status.Status(link, faults, self.tasks, cam, mic, sched,
                                         cfg["status_ms"] * 1000, cause)
        st.hashes, st.labels = hashes, labels
        st.force = self.force           # REQ_TARE and the status's reference state
        sched.collect()                 # start-up garbage (JSON, compile) before the loop
        mic.start()
        if collecting:
            self.mode.sent_blocks = ring.written

    def feed(self):
        """Feed the watchdog (once per pass, and between the start-up stages)."""
        if self.wdt is not None:
            self.wdt.feed()

    def run(self):
        st = self.status
        st.hello()
        st.send(ticks_us(), boot=True)  # the faults of the start-up, at once
        if self.mode.idles:             # the first snapshot then waits no longer than later
            try:
                self.idle.idle()
            except Exception as e:
                self._audio_failed(e)
        step = self.step
        while True:
            try:
                step()
            except Exception as e:      # a guard's own failure; the loop must go on
                self.tasks.fail(T_LOOP, e)
                time.sleep_ms(1)

    def step(self):
        wdt = self.wdt
        if wdt is not None:
            wdt.feed()
        cam, mode = self.camera, self.mode
        try:
            img = cam.capture()
        except Exception as e:          # each task is guarded on its own
            img = None
            self.tasks.fail(T_CAMERA, e)
        if img is not None:
            try:
                mode.frame(cam.last_frame, cam.frames, img)
            except Exception as e:
                self.tasks.fail(T_FORCE, e)
            img = None
        try:
            mode.listen()
        except Exception as e:
            self._audio_failed(e)
        try:
            req = self.link.poll_request()
            while req is not None:
                self._request(req)
                req = self.link.poll_request()
        except Exception as e:
            self.tasks.fail(T_REQUESTS, e)
        st = self.status
        now = ticks_us()
        if ticks_diff(now, st.t) >= st.period:
            st.send(now)
        if mode.idles:
            try:
                self.idle.idle()
            except Exception as e:
                self._audio_failed(e)

    def _audio_failed(self, e):
        self.tasks.fail(T_AUDIO, e)
        self.microphone.give_up()

    def _request(self, req):
        if req == protocol.REQ_HELLO:
            self.status.hello()
        elif req == protocol.REQ_STATUS:
            self.status.send(ticks_us())
        elif req == protocol.REQ_AUDIO_CLIP:
            self.mode.clip(ticks_us())
        elif req == protocol.REQ_TARE:  # the force model retakes its reference (status.tare)
            self.status.tare(ticks_us())

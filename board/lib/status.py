"""The hello and the once-a-second status: counters and faults, on time whatever fails.

    cause = reset_cause()               # "watchdog", "power-on"... (the hello says it)
    st = Status(link, faults, tasks, camera, mic, idle, 1000000, cause)
    st.hello()                          # at boot and on REQ_HELLO
    st.send(time.ticks_us())            # when st.t is st.period behind, and on REQ_STATUS
    st.tare(time.ticks_us())            # REQ_TARE: st.force takes its reference anew; a status

A failing status is replaced by one with the counters and faults alone, a failing hello by
one without labels and models. Each status ends a period of the loop's task guards
(``tasks.period``), checks the microphone (``mic.check``) and the heap (``HEAP_LOW``), and
collects the heap itself when no idle slot came for two periods. After a watchdog restart
the WATCHDOG fault (set by ``restarted`` at start-up) stays for ``WATCHDOG_HELD`` periods.
``start_watchdog`` comes first at start-up: one that hangs (a model, the camera) resets the
board too.

The reference fields (the force reference's state, the tares taken) follow the fault text from
the first REQ_TARE on: a host that sends one reads them, and older hosts, which never do, get
the status they know (docs/protocol.md). A tare when the force model has no reference (or none
is loaded) changes nothing; the status it is answered with says ``none`` and the same count.
"""
import time

import omv

import backend
import faults as F
import protocol
from tasks import T_HELLO, T_STATUS, short

FW_VERSION = "1.1.0"
HEAP_LOW = 16 * 1024
WATCHDOG_HELD = 10      # status periods a watchdog restart stays reported


def reset_cause():
    """Why the board last reset, as the hello reports it ("watchdog", "power-on"...)."""
    try:
        import machine
        cause = machine.reset_cause()
        for name, text in (("WDT_RESET", "watchdog"), ("PWRON_RESET", "power-on"),
                           ("HARD_RESET", "hard"), ("SOFT_RESET", "soft"),
                           ("DEEPSLEEP_RESET", "deepsleep")):
            if cause == getattr(machine, name, None):
                return text
    except Exception:                   # a port without machine.reset_cause
        pass
    return "unknown"


def restarted(cause, faults):
    """Set the WATCHDOG fault if the board restarted because its watchdog ran out."""
    if cause == "watchdog":
        faults.set(F.WATCHDOG, "restart: watchdog reset")


def start_watchdog(ms, faults):
    """``machine.WDT(timeout=ms)``, or None (``ms`` 0, or a port that has no WDT)."""
    if not ms:
        return None
    try:
        import machine
        if not hasattr(machine, "WDT"):
            return None                 # every OpenMV release has it; the unix port has not
        return machine.WDT(timeout=ms)
    except Exception as e:
        faults.set(F.WATCHDOG, "watchdog: " + short(e))
        return None


class Status:
    def __init__(self, link, faults, tasks, camera, mic, idle, period_us, cause):
        self.link, self.faults, self.tasks = link, faults, tasks
        self.camera, self.mic, self.idle = camera, mic, idle     # the counters' parts
        self.period = period_us
        self.t = time.ticks_us()        # the last status
        self.hashes = {}                # task -> model sha256 (the hello)
        self.labels = protocol.TERRAIN_LABELS
        self.cause = cause
        self._frames = 0                # camera.frames at the last status
        self._held = WATCHDOG_HELD if cause == "watchdog" else 0   # WATCHDOG fault periods
        self.force = None               # the force estimator (tare, reference_state) or None
        self.tares = 0                  # tares taken since boot (REQ_TARE with a reference)
        self.tared = False              # a REQ_TARE came: the status has the reference fields

    def hello(self):
        """The hello; whatever fails, a hello without labels and models still goes out."""
        link = self.link
        try:
            link.hello(time.ticks_us(), FW_VERSION,
                       "%s %s" % (omv.version_string(), backend.GENERATION),
                       self.hashes, self.labels, self.cause)
        except Exception as e:
            self.tasks.fail(T_HELLO, e)
            try:
                link.hello(time.ticks_us(), FW_VERSION, "", {}, (), self.cause)
            except Exception as e:
                self.tasks.fail(T_HELLO, e)

    def tare(self, now):
        """REQ_TARE: the force estimator begins or resumes a take of its reference (one with a
        reference; otherwise nothing changes); the status goes out at once, and every status
        from now on carries the reference fields."""
        self.tared = True
        force = self.force
        if force is not None and force.tare():
            self.tares += 1
        self.send(now)

    def send(self, now, boot=False):
        """The status, or one with the counters and faults alone if that fails."""
        self.idle.mark()                # no idle collection in this frame interval
        try:
            self.report(now, boot)
        except Exception as e:
            self.tasks.fail(T_STATUS, e)
            self.t = now
            try:
                self.link.status(now, frames=self.camera.frames,
                                 loop_errors=self.tasks.errors, faults=self.faults.bits,
                                 fault_text=self.faults.text(protocol.FAULT_TEXT_MAX))
            except Exception as e:
                self.tasks.fail(T_STATUS, e)

    def report(self, now, boot=False):
        """``boot``: the status sent with the hello (no period behind it to judge audio by)."""
        dt = time.ticks_diff(now, self.t)
        self.t = now
        idle, faults, cam, mic = self.idle, self.faults, self.camera, self.mic
        if time.ticks_diff(now, idle.t_gc) >= 2 * idle.every:
            idle.collect()              # no idle time for one in two periods: collect here
        fps = (cam.frames - self._frames) * 1e6 / dt if dt > 0 else 0.0
        self._frames = cam.frames
        if not boot:
            mic.check()
        self.tasks.period()
        if self._held:
            self._held -= 1
            if not self._held:
                faults.clear(F.WATCHDOG)
        heap = idle.heap_free           # free after the last collection (in the idle step)
        if heap < HEAP_LOW:
            faults.set(F.HEAP, "heap: %d B free" % heap)
        else:
            faults.clear(F.HEAP)
        ref = None                      # no reference fields for a host that never tared
        if self.tared:          # the take's state (REF_TAKING / REF_WAITING / REF_READY)
            ref = None if self.force is None else self.force.reference_state()
            if ref is None:
                ref = protocol.REF_NONE
        self.link.status(now, fps=fps, frames=cam.frames, frames_dropped=cam.dropped,
                         audio_blocks=mic.ring.written, audio_dropped=mic.dropped,
                         impacts=mic.detector.onsets, heap_free=heap,
                         loop_errors=self.tasks.errors, faults=faults.bits,
                         fault_text=faults.text(protocol.FAULT_TEXT_MAX), reference=ref,
                         tares=self.tares)

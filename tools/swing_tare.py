"""The robot's side of the tare on the virtual walk (``tools.emulate.run(tare=K)``).

A legged robot biases its foot force sensors in swing; here the host sends the paw REQ_TARE early
in every swing of the stimulus's contact schedule until a status says the force reference is
ready (docs/tare.md). :class:`SwingTare` does that on the emulator's device clock;
:func:`tare_line` says in one line what it did.
"""
from tools.virtual_paw.gait import FRAME_US     # the camera's frame period (43 FPS)


class SwingTare:
    """The robot's side of the tare on the virtual walk: once the firmware's first hello is
    out, REQ_TARE goes to the board one frame period after the lift-off of EVERY swing (a
    robot's controller knows its contact schedule; the stimulus's gait is that schedule
    here), short swings included, until a status says the reference is ``ready`` after a take
    (``tares`` > 0); then no more. The paw's take adds up the still frames of several swings
    and waits at each touchdown (docs/tare.md), so a swing shorter than the reference's
    ``frames`` K helps as much as it holds. The paw answers each tare with a status (which
    says ``taking``) and restarts its once-a-second status timer then, so a robot that tares
    every swing would never hear a periodic one: two frame periods after the touch-down of
    each swing it tared in, it asks for one (REQ_STATUS; the take has seen the first loaded
    frame by then: ``waiting``, or ``ready`` if it completed). ``sent`` lists [(device us the
    request was fed, (lift-off, touch-down) of its swing)], ``sent_us`` / ``swing`` are the
    first of them (None if no swing came), ``ready_us`` the device time of the status that
    said ready (None: none did)."""

    def __init__(self, frames):
        if not (isinstance(frames, int) and 1 <= frames <= 64):
            raise ValueError("tare: frames=%r, wanted an integer in 1..64 (the sidecar's "
                             "input.reference.frames)" % (frames,))
        self.frames = frames
        self.sent_us = self.swing = self.ready_us = None
        self.sent = []
        self._armed = False

    def update(self, msg):
        if msg.kind == "status":
            if (self.sent and self.ready_us is None and msg.reference == "ready"
                    and msg.tares):
                self.ready_us = msg.t_device_us
            return
        if msg.kind != "hello" or self._armed:
            return
        from host_emulator import runtime
        self._armed = True
        dev = runtime.device()
        self._arm(dev, dev.now_us())

    def _arm(self, dev, after_us, within_us=60e6):
        """The timer of the request in the next swing from ``after_us`` (none within
        ``within_us``: no more)."""
        swing = self.next_swing(dev.stimulus, after_us, within_us)
        if swing is not None:
            dev.add_timer(swing[0] + FRAME_US,
                          lambda d, swing=swing: self._send(d, swing), host=True)

    def _send(self, dev, swing):
        if self.ready_us is not None:       # a status said ready: the robot stops
            return
        from tools.pawlink.protocol import P, request_frame
        t = dev.now_us()
        dev.serial.feed(request_frame(P.REQ_TARE, 0)[0])
        self.sent.append((t, swing))
        if self.sent_us is None:
            self.sent_us, self.swing = t, swing
        status = request_frame(P.REQ_STATUS, 0)[0]
        dev.add_timer(swing[1] + 2 * FRAME_US, lambda d: d.serial.feed(status), host=True)
        self._arm(dev, swing[1])            # the next swing, after this one's touch-down

    @staticmethod
    def _gait(source):
        gait = getattr(source, "gait", None)
        if gait is None:
            raise ValueError("tare: stimulus %s has no contact schedule (virtual:walk has)"
                             % type(source).__name__)
        return gait

    def next_swing(self, source, after_us, within_us=60e6):
        """(lift-off or ``after_us`` if later, touch-down) in device us of the first swing of
        ``source``'s gait in which a request one frame period after that still leaves a frame
        before the touch-down; None if none starts within ``within_us``."""
        return self._swing(source, after_us, within_us, 2 * FRAME_US)

    def first_swing(self, source, after_us, within_us=60e6):
        """(lift-off or ``after_us`` if later, touch-down) in device us of the first swing of
        ``source``'s gait that leaves ``frames`` + 3 frame periods from then on (a swing that
        holds a whole take); None if none starts within ``within_us``."""
        return self._swing(source, after_us, within_us, (self.frames + 3) * FRAME_US)

    def _swing(self, source, after_us, within_us, need):
        gait = self._gait(source)
        k = max(gait.step_index(after_us), 0)
        while True:
            gait.touchdowns(gait.steps["t0"][k] + 3e6)     # the next steps drawn
            t0, stance = gait.steps["t0"], gait.steps["stance"]
            lift, down = max(t0[k] + stance[k], after_us), t0[k + 1]
            if lift - after_us > within_us:
                return None
            if down - lift >= need:
                return float(lift), float(down)
            k += 1


def tare_line(t):
    """One line of what a :class:`SwingTare` did."""
    if t.sent_us is None:
        return "not sent (no swing)"
    line = "sent in %d swing%s from %.3f s (the first %.3f-%.3f s)" % (
        len(t.sent), "" if len(t.sent) == 1 else "s", t.sent_us / 1e6, t.swing[0] / 1e6,
        t.swing[1] / 1e6)
    return line + ("; ready at %.3f s" % (t.ready_us / 1e6) if t.ready_us is not None
                   else "; no status said ready")

"""A live terminal view of a paw (rich).

The view shows the force vector, its magnitude and a sparkline of the last few seconds; the
last terrain label with every class probability; the frame rate (device-reported and measured
on the host); dropped frames, audio blocks and link messages; CRC errors and sequence gaps;
free heap; faults; the force reference's state after a tare (none, taking, ready, waiting)
and the tare count; and the clock fit (offset, drift, jitter).

``monitor(paw)`` runs it live. ``capture(paw, duration)`` renders one frame to a string after
``duration`` seconds, for tests and the README (``python -m tools.pawlink monitor PORT --once``).
"""
import collections
import io
import math
import time

from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

BARS = "▁▂▃▄▅▆▇█"


def sparkline(values, width=40):
    """Unicode bars of the last ``width`` values, scaled to their own range."""
    values = list(values)[-width:]
    if not values:
        return ""
    lo, hi = min(values), max(values)
    span = hi - lo or 1.0
    return "".join(BARS[min(len(BARS) - 1, int((v - lo) / span * len(BARS)))] for v in values)


class MonitorState:
    """What the view shows, updated message by message."""

    def __init__(self, history=86):
        self.force = None
        self.magnitudes = collections.deque(maxlen=history)
        self.terrain = None
        self.status = None
        self.hello = None
        self.counts = collections.Counter()
        self._force_times = collections.deque(maxlen=44)

    def update(self, msg):
        self.counts[msg.kind] += 1
        if msg.kind == "force":
            self.force = (msg.fx, msg.fy, msg.fz)
            self.magnitudes.append(math.sqrt(msg.fx ** 2 + msg.fy ** 2 + msg.fz ** 2))
            self._force_times.append(msg.t_device_us)
        elif msg.kind == "terrain":
            self.terrain = msg
        elif msg.kind == "status":
            self.status = msg
        elif msg.kind == "hello":
            self.hello = msg

    def force_rate(self):
        """Force messages per device second over the last second or so."""
        times = self._force_times
        if len(times) < 2 or times[-1] == times[0]:
            return 0.0
        return (len(times) - 1) * 1e6 / (times[-1] - times[0])

    def render(self, stats, clock, source=""):
        title = "TRACE Paw"
        if self.hello is not None:
            h = self.hello.fields
            title += "  fw %s  profile %s" % (h["fw_version"], h["profile"])
        force = Table.grid(padding=(0, 2))
        if self.force is None:
            force.add_row("force", "waiting for data")
        else:
            fx, fy, fz = self.force
            force.add_row("force [N]", "fx %+7.2f  fy %+7.2f  fz %+7.2f" % (fx, fy, fz))
            force.add_row("|F| [N]", "%7.2f  %s" % (self.magnitudes[-1],
                                                     sparkline(self.magnitudes)))
        terrain = Table.grid(padding=(0, 2))
        if self.terrain is None:
            terrain.add_row("terrain", "no footstep yet")
        else:
            t = self.terrain
            terrain.add_row("terrain", Text(t.label, style="bold"),
                            "  ".join("%s %.2f" % kv for kv in t.probabilities.items()))
        health = Table.grid(padding=(0, 2))
        s = self.status.fields if self.status is not None else {}
        health.add_row("rate", "%.1f FPS device, %.1f Hz force messages"
                       % (s.get("fps", 0.0), self.force_rate()))
        health.add_row("drops", "frames %d  audio %d  link %d  lost messages %d"
                       % (s.get("frames_dropped", 0), s.get("audio_dropped", 0),
                          s.get("link_dropped", 0), stats.lost))
        health.add_row("errors", "CRC %d  bad headers %d  sequence gaps %d  loop %d"
                       % (stats.crc_errors, stats.header_errors, stats.seq_gaps,
                          s.get("loop_errors", 0)))
        health.add_row("heap free", "%d B" % s["heap_free"] if s else "-")
        faults = ", ".join(s.get("fault_names", [])) or "none"
        if s.get("fault_text"):
            faults += "  (%s)" % s["fault_text"]
        health.add_row("faults", Text(faults, style="red" if s.get("faults") else "green"))
        if s.get("reference") is not None:      # from the first tare on (docs/protocol.md)
            health.add_row("reference", "%s  tares %d" % (s["reference"], s["tares"]))
        if clock.ready:
            health.add_row("clock", "offset %.6f s  drift %+.1f ppm  jitter %.0f us"
                           % (clock.offset, clock.drift_ppm, clock.jitter_us))
        else:
            health.add_row("clock", "no host times (recorded log)")
        return Panel(Group(force, terrain, health), title=title, subtitle=source)


def monitor(paw, refresh_hz=4.0):
    """Run the live view until Ctrl-C."""
    state = MonitorState()
    with Live(state.render(paw.stats, paw.clock, paw.connection.source),
              refresh_per_second=refresh_hz) as live:
        last = 0.0
        try:
            for msg in paw.messages():
                state.update(msg)
                now = time.monotonic()
                if now - last > 1.0 / refresh_hz:
                    last = now
                    live.update(state.render(paw.stats, paw.clock, paw.connection.source))
        except KeyboardInterrupt:
            pass


def capture(paw, duration, width=100):
    """Collect messages for ``duration`` seconds; return the view rendered as plain text."""
    state = MonitorState()
    for msg in paw.messages(duration):
        state.update(msg)
    console = Console(width=width, record=True, file=io.StringIO(), color_system=None)
    console.print(state.render(paw.stats, paw.clock, paw.connection.source))
    return console.export_text()

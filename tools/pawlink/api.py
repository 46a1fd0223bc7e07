"""The Python interface for users' own nodes: iterate over messages, or register callbacks.

    import pawlink              # installed; in the repository: from tools import pawlink

    for msg in pawlink.open("/dev/ttyACM0"):
        if msg.kind == "force":
            print(msg.t_host, msg.fx, msg.fy, msg.fz)

    paw = pawlink.open("/dev/ttyACM0")
    paw.on("terrain", lambda m: print(m.label, m.probabilities))
    paw.run(duration=10)

Every message has ``kind`` (``force``, ``terrain``, ``status``, ``hello``, ``frame``,
``audio_clip``), ``seq``, ``t_device_us`` (device µs, monotonic per session), ``t_host`` (host
``time.time()`` seconds at which the data was measured, from the clock fit) and its fields as
attributes (docs/protocol.md). Terrain messages also carry ``probabilities`` (label ->
probability) and ``t_impact_host``.

    paw.tare()                  # in swing: the paw retakes its unloaded force reference
"""
import collections

from .connection import Connection
from .protocol import P

KINDS = ("hello", "force", "terrain", "status", "frame", "audio_clip")


class Paw:
    """A connected paw: iterable of messages, plus callbacks per message kind."""

    def __init__(self, connection):
        self.connection = connection
        self._handlers = collections.defaultdict(list)

    @property
    def stats(self):
        return self.connection.stats

    @property
    def clock(self):
        return self.connection.clock

    @property
    def hello(self):
        return self.connection.hello

    def on(self, kind, callback):
        """Call ``callback(msg)`` for each message of ``kind`` (or ``"*"`` for every one)."""
        if kind != "*" and kind not in KINDS:
            raise ValueError("unknown message kind %r; choose from %s or '*'"
                             % (kind, ", ".join(KINDS)))
        self._handlers[kind].append(callback)
        return self

    def messages(self, duration=None):
        """Messages (see the module docstring) for ``duration`` seconds (None: until closed)."""
        return self.connection.messages(duration)

    __iter__ = messages

    def run(self, duration=None):
        """Dispatch messages to the registered callbacks until ``duration`` or close()."""
        for msg in self.messages(duration):
            for callback in self._handlers.get(msg.kind, ()):
                callback(msg)
            for callback in self._handlers.get("*", ()):
                callback(msg)

    def request_audio_clip(self):
        """Ask the paw for the raw audio of its last impact window (an ``audio_clip`` message)."""
        return self.connection.request(P.REQ_AUDIO_CLIP)

    def tare(self):
        """Ask the paw to retake its force model's unloaded reference from its next still
        frames (``input.reference.frames`` of its sidecar, K = 8: 186 ms of swing in all): send
        it while the foot is in the air, early in a swing, and again in every swing until a
        status says ``"ready"``. A take stops at a frame that is not still (a touch-down) and
        goes on at the next tare (``"waiting"`` until then), so short swings add up; the old
        reference stays in use meanwhile. The paw answers with a status whose ``reference`` is
        ``"taking"`` and whose ``tares`` is one more, or ``"none"`` (nothing changed) when its
        force model has no reference or none is loaded. True if the request was written."""
        return self.connection.request(P.REQ_TARE)

    def close(self):
        self.connection.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open(source, **options):
    """A :class:`Paw` on ``source`` (serial port, pty, URL or log file); options go to
    :class:`tools.pawlink.connection.Connection`."""
    return Paw(Connection(source, **options))

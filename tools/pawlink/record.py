"""Record a paw to MCAP with ROS 2 schemas (and optionally CSV).

Topics: ``/paw/force`` geometry_msgs/msg/WrenchStamped (torque zero, frame id configurable),
``/paw/terrain`` vision_msgs/msg/Classification (results sorted by score, stamped at the
impact), ``/diagnostics`` diagnostic_msgs/msg/DiagnosticArray (one status per second; level
WARN on faults, ERROR when the camera or force model fails), ``/paw/hello``
std_msgs/msg/String (the hello as JSON). Header stamps and log times are host times from the
clock fit. A recorded log has no host times, so there they are device seconds since boot.

Crash safety: the file is written without a user-space buffer, in small chunks (``chunk_kib``,
16 KiB by default, about 3 s of data). A killed recorder leaves every finished chunk on disk.
:func:`read_mcap` reads such a file up to its last complete chunk, where summary-based readers
need the footer that was never written.
"""
import json
import os
import time

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

from . import rosmsgs
from .csvout import CsvWriter
from .protocol import P

STRING = ("std_msgs/msg/String", "string data\n")


class Recorder:
    """Write messages to an MCAP file (and a CSV)."""

    def __init__(self, path, frame_id="paw", chunk_kib=16, csv_path=None, labels=None):
        self.path = str(path)
        self.frame_id = frame_id
        self._fh = _DirectFile(self.path)
        self._writer = Writer(self._fh, chunk_size=chunk_kib * 1024)
        self._schemas = {kind: self._writer.register_msgdef(*definition)
                         for kind, definition in rosmsgs.SCHEMAS.items()}
        self._schemas["hello"] = self._writer.register_msgdef(*STRING)
        self._csv_path = csv_path
        self._csv = None
        self._labels = labels
        self.counts = {}

    def write(self, msg, clock=None):
        """Record one message; kinds without a topic (frames, clips) go to the CSV only."""
        if self._csv_path and self._csv is None:
            self._csv = CsvWriter(self._csv_path, self._labels or P.TERRAIN_LABELS)
        if self._csv is not None:
            self._csv.write(msg)
        if msg.kind == "hello":
            data = {"data": json.dumps(msg.fields, sort_keys=True)}
            topic = "/paw/hello"
        else:
            data = rosmsgs.to_ros(msg, self.frame_id, clock)
            topic = rosmsgs.TOPICS.get(msg.kind)
            if data is None:
                return
        log_ns = int(round(rosmsgs.msg_time(msg, clock) * 1e9))
        self._writer.write_message(topic, self._schemas[msg.kind], data, log_time=log_ns,
                                   publish_time=log_ns, sequence=msg.seq)
        self.counts[msg.kind] = self.counts.get(msg.kind, 0) + 1

    def close(self):
        self._writer.finish()
        self._fh.close()
        if self._csv is not None:
            self._csv.close()


class _DirectFile:
    """A write-through file: every write reaches the kernel at once, so SIGKILL loses nothing
    already written (a raw FileIO would be wrapped in a BufferedWriter by mcap)."""

    def __init__(self, path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data):
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]
        self._pos += len(data)
        return len(data)

    def tell(self):
        return self._pos

    def flush(self):
        pass

    def close(self):
        os.close(self._fd)


def record(paw, out, frame_id="paw", csv_path=None, duration=None, chunk_kib=16, progress=None):
    """Record messages from a :class:`tools.pawlink.api.Paw` until ``duration`` or Ctrl-C.
    A live paw is asked for a status once its first message is in, so that the recording
    says the paw's state (the force model's reference among it) from its start, not up to a
    second later (a log being replayed has no port: nothing is sent)."""
    rec = Recorder(out, frame_id, chunk_kib, csv_path,
                   labels=paw.connection.decoder.labels if csv_path else None)
    last = time.monotonic()
    asked = False
    try:
        for msg in paw.messages(duration):
            rec.write(msg, paw.clock)
            if not asked:
                asked = True
                paw.connection.request(P.REQ_STATUS)
            if progress is not None and time.monotonic() - last > 1.0:
                last = time.monotonic()
                progress(rec.counts, paw.stats)
    except KeyboardInterrupt:
        pass
    finally:
        rec.close()
    return rec.counts


def read_mcap(path):
    """Yield ``(topic, ros_message, log_time_ns)`` from an MCAP file, also a truncated one."""
    factory = DecoderFactory()
    schemas, channels, decoders = {}, {}, {}
    with open(path, "rb") as fh:
        reader = StreamReader(fh, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if channel.id not in decoders:
                        decoders[channel.id] = factory.decoder_for(
                            channel.message_encoding, schemas[channel.schema_id])
                    yield channel.topic, decoders[channel.id](record.data), record.log_time
        except McapError:       # the end of a file whose writer was killed
            return

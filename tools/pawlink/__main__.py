"""``pawlink {decode,monitor,record,serve}``: the paw's robot-side client.

The installed package's console command (tools/pawlink/pyproject.toml); in the repository
``python -m tools.pawlink`` is the same command.

    decode FILE --csv OUT [--force]   one CSV row per message; CRC errors and gaps on stderr
    monitor PORT [--once --duration S]
    record PORT --out FILE.mcap [--csv OUT] [--frame-id paw] [--duration S] [--force]
    serve PORT [--host 127.0.0.1] [--port 8765]
    tare PORT [--duration S]          REQ_TARE (the foot in the air); prints the paw's answer
    (live commands: [--baud B] [--hello-timeout S] [--reconnect-timeout S])

PORT is a serial device (/dev/ttyACM0), the emulator's pty (/dev/pts/N), a pyserial URL
(socket://host:port) or a recorded serial log file.

A port that goes away is reopened when it comes back, forever unless ``--reconnect-timeout S``:
then no message for S seconds (the port gone, or open but silent) is an error (``record``
keeps what it wrote, a valid MCAP file).

Every error is one line naming the file or port, exit status 2. Outputs are checked before
anything is opened: an existing file is refused unless ``--force``, an output that is the input
always. ``decode`` streams (memory flat in the log's size); a message of another protocol
version is an error.
"""
import argparse
import collections
import os
import sys
from pathlib import Path

import serial

from . import api
from .cli import run_command, wait_seconds
from .connection import DEFAULT_BAUD, NoHello, ProtocolMismatch
from .csvout import CsvWriter
from .decoder import Decoder
from .protocol import P


class CliError(Exception):
    """A problem the CLI reports in one line (exit status 2)."""


def check_output(path, what, inputs=(), force=False):
    """Raise CliError unless ``path`` may be written: not one of ``inputs``, not a directory,
    in a folder that exists, and new unless ``force``."""
    p = Path(path)
    for source in inputs:
        if source and Path(source).exists() and p.exists() and p.resolve() == Path(
                source).resolve():
            raise CliError("%s: is the input %s; write the %s to another file"
                           % (path, source, what))
    if p.is_dir():
        raise CliError("%s: is a directory; give a file name for the %s" % (path, what))
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise CliError("%s: folder %s does not exist" % (path, parent))
    if p.exists() and not force:
        raise CliError("%s: exists; --force overwrites it" % path)
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise CliError("%s: cannot write there (permission denied)" % path)


def decode(path, csv_path=None, err=sys.stderr, chunk=1 << 16):
    """Decode a recorded serial log as a stream (memory does not grow with the log's size);
    write the CSV row by row; print a summary on ``err``. A message of another protocol
    version is a :class:`CliError` (after what could be decoded is written)."""
    dec = Decoder()
    kinds = collections.Counter()
    writer = None
    try:
        with open(path, "rb") as fh:
            while True:
                data = fh.read(chunk)
                for msg in dec.feed(data, final=not data):
                    kinds[msg.kind] += 1
                    if csv_path:
                        if writer is None:      # after a first hello its labels are known
                            writer = CsvWriter(csv_path, dec.labels)
                        writer.write(msg)
                if not data:
                    break
        if csv_path and writer is None:
            writer = CsvWriter(csv_path, dec.labels)
    finally:
        if writer is not None:
            writer.close()
    err.write("%s: %s\n" % (path, ", ".join("%d %s" % (n, k) for k, n in sorted(kinds.items()))
                            or "no messages"))
    err.write("%s\n" % dec.stats.summary())
    if dec.stats.version_mismatch:
        raise CliError("%s: %d messages of protocol version %s; this decoder reads version %d "
                       "(update tools/pawlink or the firmware)"
                       % (path, dec.stats.version_mismatch, dec.other_version, P.VERSION))
    return dec.stats


def _progress(counts, stats):
    sys.stderr.write("\rrecorded %s | %d CRC errors, %d lost   "
                     % (", ".join("%d %s" % (n, k) for k, n in sorted(counts.items())),
                        stats.crc_errors, stats.lost))
    sys.stderr.flush()


def tare(paw, port, seconds=5.0):
    """Send REQ_TARE and return the paw's answer as one line; CliError when its force model has
    no reference or no answer comes within ``seconds``. A status is asked for first, so that
    the answer is told from a status already on its way: the answer is the first status after
    the tare with the reference fields and another tare count (or ``none``)."""
    before, sent = False, False         # before: the tare count of the status before the tare
    for msg in paw.messages(seconds):
        if msg.kind != "status":
            if before is False and not sent:
                paw.connection.request(P.REQ_STATUS)
                sent = True             # the status request
            continue
        if before is False:
            before = msg.tares          # None: no tare since the paw booted
            if not paw.tare():
                raise CliError("%s: could not write the tare request" % port)
            continue
        if msg.reference == "none":
            raise CliError("%s: the paw's force model has no reference to tare (a model "
                           "without input.reference, or none loaded): nothing changed" % port)
        if msg.reference is not None and msg.tares != before:
            return "%s: tare %d taken, reference %s" % (port, msg.tares, msg.reference)
    raise CliError("%s: no answer to the tare within %g s" % (port, seconds))


def _serve_module():
    """``serve``, whose foxglove-sdk is the package's ``serve`` extra."""
    try:
        from . import serve
    except ImportError as exc:
        if exc.name != "foxglove":
            raise
        raise CliError("serve needs the foxglove-sdk package: pip install 'pawlink[serve]' "
                       "(or pip install foxglove-sdk)") from None
    return serve


def main(argv=None):
    prog = "python -m tools.pawlink" if __package__ == "tools.pawlink" else "pawlink"
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("decode", help="decode a recorded serial log")
    p.add_argument("file")
    p.add_argument("--csv", default=None, help="write one row per message here")
    p.add_argument("--force", action="store_true", help="overwrite an existing --csv file")

    def live(name, help_text):
        q = sub.add_parser(name, help=help_text)
        q.add_argument("port", help="serial device, pty, pyserial URL or recorded log")
        q.add_argument("--baud", type=int, default=DEFAULT_BAUD,
                       help="baud rate (default %(default)s). USB ignores the rate except that "
                            "921600 and 12000000 put OpenMV 4.x in IDE debug mode and 921600 "
                            "hands OpenMV 5.0's port to the OpenMV protocol: the paw's data "
                            "would not arrive. A UART link needs its own rate (config.json "
                            "uart.baud, default 921600)")
        q.add_argument("--hello-timeout", type=float, default=5.0)
        q.add_argument("--reconnect-timeout", type=wait_seconds, default=None, metavar="S",
                       help="stop with an error once no message came for S seconds (the paw "
                            "unplugged and not back, or silent); default: wait forever")
        q.add_argument("--duration", type=float, default=None, help="stop after S seconds")
        return q

    q = live("monitor", "live terminal view")
    q.add_argument("--once", action="store_true",
                   help="collect for --duration (default 3 s), print one view and exit")
    q = live("record", "record MCAP (ROS 2 schemas) and optionally CSV")
    q.add_argument("--out", required=True, help="FILE.mcap")
    q.add_argument("--csv", default=None)
    q.add_argument("--frame-id", default="paw", help="frame id of the WrenchStamped headers")
    q.add_argument("--chunk-kib", type=int, default=16,
                   help="MCAP chunk size: a killed recorder loses at most one chunk")
    q.add_argument("--force", action="store_true", help="overwrite existing --out / --csv files")
    live("tare", "ask the paw to retake its unloaded force reference (send it with the foot "
                 "in the air); --duration: seconds to wait for the answer (default 5)")
    q = live("serve", "live Foxglove WebSocket server")
    q.add_argument("--host", default="127.0.0.1", help="bind address (default localhost only)")
    q.add_argument("--port", dest="ws_port", type=int, default=8765)
    q.add_argument("--frame-id", default="paw")
    args = parser.parse_args(argv)

    def where(exc):                         # a file that cannot be read or written after all
        return exc.filename or getattr(args, "out", None) or getattr(args, "file", "")

    return run_command(lambda: _command(args), [
        ((CliError, NoHello, ProtocolMismatch, serial.SerialException, ConnectionError), 2,
         lambda exc: "error: %s" % str(exc).strip().splitlines()[0]),
        (OSError, 2, lambda exc: "error: %s: %s" % (where(exc), exc.strerror or exc)),
        (KeyboardInterrupt, 130, None),
    ])


def _command(args):
    """The command's work; :func:`main` turns its expected errors into one line."""
    if args.command == "decode":
        if not Path(args.file).is_file():
            raise CliError("%s: no such log file" % args.file)
        if args.csv:
            check_output(args.csv, "CSV", [args.file], args.force)
        decode(args.file, args.csv)
        return 0
    if args.command == "record":        # every output checked before anything is opened
        check_output(args.out, "MCAP recording", [args.port], args.force)
        if args.csv:
            check_output(args.csv, "CSV", [args.port, args.out], args.force)
            if Path(args.csv).resolve() == Path(args.out).resolve():
                raise CliError("%s: given as both --out and --csv" % args.csv)
    if args.command == "serve":
        serve = _serve_module()
    paw = api.open(args.port, baudrate=args.baud, hello_timeout=args.hello_timeout,
                   reconnect_timeout=args.reconnect_timeout)
    if args.command == "tare":
        sys.stdout.write(tare(paw, args.port, args.duration or 5.0) + "\n")
    elif args.command == "monitor":
        from . import monitor
        if args.once or args.duration:
            sys.stdout.write(monitor.capture(paw, args.duration or 3.0))
        else:
            monitor.monitor(paw)
    elif args.command == "record":
        from . import record
        try:
            counts = record.record(paw, args.out, args.frame_id, args.csv, args.duration,
                                   args.chunk_kib, progress=_progress)
        finally:
            sys.stderr.write("\n")         # ends the progress line (before an error's too)
        sys.stderr.write("%s: %s\n%s\n" % (args.out, counts, paw.stats.summary()))
    else:
        serve.serve(paw, args.host, args.ws_port, args.frame_id, args.duration,
                    announce=lambda text: sys.stderr.write(text + "\n"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

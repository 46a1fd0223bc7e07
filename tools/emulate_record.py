"""``pawlink record`` on the emulator: the firmware's link, decoded, into pawlink's recorder.

    python -m tools.emulate_record --stimulus virtual:stand,unit=25,fz=90 --seconds 5 \\
        --out build/stand.mcap --csv build/stand.csv [--firmware 4.4] [--no-tare]

Runs ``board/main.py`` under the emulator on the repository's models (``tools.emulate.run`` on
a flash of ``tools.emulate.stage``); every message its decoder (``tools.pawlink.decoder``)
takes from the USB bytes goes, in order, to ``tools.pawlink.record.Recorder``: the MCAP and
CSV writers that ``pawlink record PORT --out F --csv C`` writes through, with the labels of the
paw's hello. What differs from a real recording: the emulator's messages have no host time
(no clock fit: the ``t_host`` cells are empty, the MCAP stamps are device seconds, as for a
recorded log), and the recording starts at boot, not when a client connects. The robot's
tare (``tools.swing_tare.SwingTare``) is on by default when the force model has a reference
and the stimulus a contact schedule (``virtual:walk``, ``virtual:stand``), as in
``tools.emulate``.
"""
import argparse
import os
import sys
import tempfile

from tools import emulate
from tools.pawlink.protocol import P
from tools.pawlink.record import Recorder


class RecordSink:
    """A ``tools.emulate.run`` ``live`` sink: each message to a pawlink :class:`Recorder`,
    made at the first message with the labels of the hello when that is the first (the
    decoder's default labels otherwise, as ``pawlink record`` without a hello)."""

    def __init__(self, out, csv_path=None):
        self.out, self.csv_path = out, csv_path
        self.recorder = None

    def update(self, msg):
        if self.recorder is None:
            labels = (msg.fields.get("labels") if msg.kind == "hello" else None)
            self.recorder = Recorder(self.out, csv_path=self.csv_path,
                                     labels=labels or P.TERRAIN_LABELS)
        self.recorder.write(msg, None)

    def close(self):
        if self.recorder is not None:
            self.recorder.close()
        return {} if self.recorder is None else dict(self.recorder.counts)


def record(stimulus, out, csv_path=None, seconds=5.0, firmware="4.4", tare=None,
           costs="central"):
    """Run the firmware on ``stimulus`` for ``seconds`` device seconds, recording to ``out``
    (MCAP) and ``csv_path``; returns (RunResult, tools.emulate.Recorder, MCAP counts, notes).
    ``tare``: None (the robot's default, as ``tools.emulate``), True or False."""
    from host_emulator import stimulus as stimuli
    source = stimuli.parse(stimulus)        # a bad spec: StimulusError before anything runs
    sink = RecordSink(out, csv_path)
    with tempfile.TemporaryDirectory(prefix="paw-record-") as tmp:
        flash, notes = emulate.stage(tmp)
        if tare is None:
            has_gait = getattr(source, "gait", None) is not None
            tare = has_gait and emulate.reference_frames(flash, None) is not None
        try:
            result, rec, _ = emulate.run(firmware, seconds, source, live=sink, flash=flash,
                                         costs=costs,
                                         tare=emulate.reference_frames(flash) if tare else None)
        finally:
            counts = sink.close()
    return result, rec, counts, notes


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.emulate_record",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--stimulus", default="virtual:stand")
    ap.add_argument("--seconds", type=float, default=5.0, help="device seconds (default 5)")
    ap.add_argument("--out", required=True, help="the MCAP recording")
    ap.add_argument("--csv", default=None, help="the CSV (pawlink record --csv)")
    ap.add_argument("--firmware", choices=emulate.profiles.NAMES, default="4.4")
    ap.add_argument("--costs", choices=("central", "pessimistic"), default="central")
    ap.add_argument("--tare", action=argparse.BooleanOptionalAction, default=None,
                    help="the robot's tare in the stimulus's swing (default: when the force "
                         "model has a reference and the stimulus a contact schedule)")
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        sys.stderr.write("error: --seconds %g: give a run length > 0\n" % args.seconds)
        return 2
    for path in filter(None, (args.out, args.csv)):
        parent = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(parent):
            sys.stderr.write("error: %s: no folder %s to write into\n" % (path, parent))
            return 2
    from host_emulator import stimulus
    try:
        result, rec, counts, notes = record(args.stimulus, args.out, args.csv, args.seconds,
                                            args.firmware, args.tare, args.costs)
    except stimulus.StimulusError as exc:
        sys.stderr.write("error: %s\n" % exc)
        return 2
    for n in notes:
        sys.stderr.write("model   %s\n" % n)
    if result.error:
        sys.stderr.write(result.error + "\n")
    if rec.tare is not None:
        sys.stderr.write("tare    %s\n" % emulate.tare_line(rec.tare))
    sys.stderr.write("%s: %s\n%s\n" % (args.out, counts, rec.decoder.stats.summary()))
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())

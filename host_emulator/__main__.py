"""``python -m host_emulator run [SCRIPT] [--flash DIR] [options]``: run board code on the emulated
Nicla Vision (docs/emulator.md)."""

import argparse
import sys

from host_emulator import profiles, runner, runtime, stimulus


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m host_emulator",
        description="Run OpenMV board code on an emulated Nicla Vision.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a board script")
    run.add_argument("script", nargs="?", default=None,
                     help="the script to run as main.py (default: main.py of --flash)")
    run.add_argument("--firmware", choices=profiles.NAMES, default="4.4",
                     help="firmware profile (default 4.4)")
    run.add_argument("--seconds", type=float, default=None,
                     help="stop after this much device time")
    run.add_argument("--flash", default=None,
                     help="the flash folder, as staged (default: a flash staged for the script "
                          "when pyproject.toml [tool.host_emulator.flash] declares a stager for "
                          "it, as for board/main.py; else the script's folder)")
    run.add_argument("--stimulus", default="constant",
                     help="constant[:LEVEL] | png:DIR | wav:FILE | virtual:walk|stand[,...] | A+B")
    run.add_argument("--truth", default=None, help="write ground truth CSV per camera frame")
    run.add_argument("--serial-log", default=None, help="save every byte sent over USB/UART")
    run.add_argument("--pty", action="store_true", help="expose USB_VCP as a pseudo-terminal")
    run.add_argument("--realtime", action="store_true", help="pace the run to the wall clock")
    run.add_argument("--costs", choices=runtime.COST_SETS, default="central",
                     help="device-time cost set (default central; docs/device_time.md)")
    args = parser.parse_args(argv)
    try:
        result = runner.run(args.script, firmware=args.firmware, seconds=args.seconds,
                            flash=args.flash, stimulus=args.stimulus, truth=args.truth,
                            serial_log=args.serial_log, pty=args.pty, realtime=args.realtime,
                            quiet=False, costs=args.costs)
    except (stimulus.StimulusError, OSError) as exc:      # staging.FlashError is an OSError
        sys.stderr.write("error: %s\n" % exc)
        return 2
    except KeyboardInterrupt:
        return 130
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())

"""``python -m tools.virtual_paw dataset|preview``: write a dataset or the preview image."""
import argparse
import sys

from tools.virtual_paw.generate import DEFAULT_CLIPS_PER_CLASS, DEFAULT_FRAMES


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.virtual_paw", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dataset", help="write a dataset directory (docs/dataset_format.md)")
    d.add_argument("--out", required=True, help="output directory")
    d.add_argument("--frames", type=int, default=DEFAULT_FRAMES)
    d.add_argument("--clips-per-class", type=int, default=DEFAULT_CLIPS_PER_CLASS)
    d.add_argument("--unit", type=int, default=0, help="unit seed (which physical paw)")
    d.add_argument("--seed", type=int, default=0, help="scenario seed")
    d.add_argument("--spread", type=float, default=None,
                   help="acoustic overlap of the terrains (default 1.0; make calibration: "
                        "docs/calibration.md)")
    d.add_argument("--patches", type=int, default=None,
                   help="recording patches per terrain (default 1; make calibration: "
                        "docs/calibration.md)")
    d.add_argument("--patch-octaves", type=float, default=None,
                   help="s.d. of the patches' spectral centres in octaves (default 0)")
    d.add_argument("--acoustics", default=None,
                   help="acoustic preset (paper: microphone.CALIBRATED, the spread and recording "
                        "patches fitted to the paper's Table II; not with --spread / --patches / "
                        "--patch-octaves; docs/calibration.md), or several joined by + "
                        "(paper+default: each terrain's clips once per preset, in that order; "
                        "make train's terrain dataset)")
    d.add_argument("--camera", choices=("default", "paper", "paper-rig"), default=None,
                   help="camera preset (default: the shipped paw's; paper: the sensor gain "
                        "calibrated against the paper's force figures; paper-rig: the same "
                        "with the labels of --rig paper, docs/calibration.md)")
    d.add_argument("--rig", choices=("default", "paper"), default=None,
                   help="labels as a rig records them (default: the true force; paper: the "
                        "published rig's per-frame pose error, a yaw error fitted to the paper's "
                        "force figures, tools/virtual_paw/rig.py, docs/calibration.md)")
    d.add_argument("--force", action="store_true",
                   help="replace a dataset already in --out (it is refused otherwise)")
    p = sub.add_parser("preview", help="write the contact sheet and terrain spectrograms")
    p.add_argument("--out", required=True, help="PNG file")
    p.add_argument("--unit", type=int, default=0)
    args = ap.parse_args(argv)
    from tools.dataset import DatasetError, check_target
    try:
        if args.command == "dataset":
            from tools.virtual_paw.generate import generate
            if args.frames < 0 or args.clips_per_class < 0:
                ap.error("--frames and --clips-per-class must be >= 0")
            from tools.virtual_paw.generate import acoustics_names
            try:
                several = len(acoustics_names(args.acoustics)) > 1
            except ValueError as e:
                ap.error("--acoustics: %s" % e)
            check_target(args.out, force=args.force,       # before any frame is rendered
                         hint="--force replaces it")
            if args.spread is not None and not 0.5 <= args.spread <= 5.0:
                ap.error("--spread must be in 0.5..5")
            if args.patches is not None and not 1 <= args.patches <= 47:
                ap.error("--patches must be in 1..47")
            if args.patch_octaves is not None and not 0.0 <= args.patch_octaves <= 2.0:
                ap.error("--patch-octaves must be in 0..2")
            if (args.acoustics == "paper" or several) and (
                    args.spread, args.patches, args.patch_octaves) != (None, None, None):
                ap.error("--acoustics %s sets --spread, --patches and --patch-octaves itself"
                         % args.acoustics)
            n, m = generate(args.out, args.frames, args.clips_per_class, args.unit, args.seed,
                            force=args.force, spread=args.spread, patches=args.patches,
                            patch_octaves=args.patch_octaves, camera=args.camera,
                            acoustics=args.acoustics, rig=args.rig)
            print("wrote %d frames and %d clips to %s" % (n, m, args.out))
        else:
            from tools.virtual_paw.preview import preview
            preview(args.out, unit=args.unit)
            print("wrote %s" % args.out)
    except DatasetError as e:
        print("error: %s" % e, file=sys.stderr)
        return 2
    except OSError as e:
        print("error: %s: %s" % (e.filename or args.out, e.strerror or e), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

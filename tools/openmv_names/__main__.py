"""``python -m tools.openmv_names``: write host_emulator/openmv/names/<profile>.json."""
import argparse
import json
import os
import sys

import tools.openmv_names as package
from tools.openmv_names.extract import extract
from tools.openmv_names.sources import PROFILES

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT_DIR = os.path.join(REPO, "host_emulator", "openmv", "names")


def main(argv=None):
    p = argparse.ArgumentParser(description=package.__doc__.split("\n")[0])
    p.add_argument("--openmv", default="/work/.mirror/openmv+openmv/repo",
                   help="bare mirror of openmv/openmv")
    p.add_argument("--micropython", default="/work/.mirror/openmv+micropython/repo",
                   help="bare mirror of openmv/micropython (the firmware's fork)")
    p.add_argument("--profile", action="append", choices=sorted(PROFILES),
                   help="profile(s) to write (default: all)")
    p.add_argument("--out", default=OUT_DIR)
    args = p.parse_args(argv)
    for path, what in ((args.openmv, "--openmv"), (args.micropython, "--micropython")):
        if not os.path.isdir(path):
            p.error("%s: no such mirror: %s" % (what, path))
    os.makedirs(args.out, exist_ok=True)
    for profile in args.profile or sorted(PROFILES):
        data = extract(profile, args.openmv, args.micropython)
        path = os.path.join(args.out, profile + ".json")
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1, sort_keys=False)
            fh.write("\n")
        print("%s: %d modules, %d classes -> %s" % (
            profile, len(data["modules"]), len(data["classes"]), os.path.relpath(path, REPO)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Was a virtual dataset made with these presets? (``make calibration`` regenerates it if not.)

``python -m tools.virtual_paw.provenance DIR acoustics=paper camera=paper-rig rig=paper``
exits 0 when DIR's manifest says it was written with each named preset as the preset is now
(its values, not only its name), 1 otherwise (no dataset, another preset, changed values).
"""
import json
import os
import sys

KINDS = ("acoustics", "camera", "rig")


def recorded(provenance, kind):
    """The preset name a manifest's ``provenance`` records for ``kind`` ("default" when
    absent), or None when its recorded values are not the preset's current ones."""
    from tools.virtual_paw import camera, rig
    if kind == "acoustics":
        return provenance.get("acoustics", "default")
    entry = provenance.get(kind)
    if entry is None:
        return "default"
    presets = camera.PRESETS if kind == "camera" else rig.PRESETS
    name = entry.get("preset")
    if name not in presets or {k: v for k, v in entry.items() if k != "preset"} != presets[name]:
        return None
    return name


def matches(root, **want):
    """True if the dataset at ``root`` was made with every ``kind=preset`` of ``want``."""
    try:
        with open(os.path.join(root, "manifest.json")) as f:
            prov = json.load(f).get("provenance", {})
    except (OSError, ValueError):
        return False
    return all(recorded(prov, kind) == name for kind, name in want.items())


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    want = dict(a.split("=", 1) for a in argv[1:] if "=" in a)
    if not argv or len(want) != len(argv) - 1 or not set(want) <= set(KINDS):
        print("usage: python -m tools.virtual_paw.provenance DIR [%s=PRESET ...]"
              % "=PRESET ".join(KINDS), file=sys.stderr)
        return 2
    return 0 if matches(argv[0], **want) else 1


if __name__ == "__main__":
    sys.exit(main())

"""The inputs of training: datasets (a virtual one generated when absent, other units next
to it) and their features computed by the firmware's code (``tools/features.py``), cached
under build/features by content."""
import hashlib
import os
import subprocess
import sys

import numpy as np

from tools import dataset as dataset_mod
from tools import features
from tools.train import reference as ref_mod
from tools.train.metrics import AXES

CACHE = os.path.join("build", "features")


def log(msg):
    print("[train] " + msg, file=sys.stderr, flush=True)


def ensure_dataset(root, **options):
    """Generate a virtual-paw dataset into ``root`` unless it exists (options: frames,
    clips_per_class, unit, seed)."""
    if os.path.exists(root):
        return False
    cmd = [sys.executable, "-m", "tools.virtual_paw", "dataset", "--out", root]
    for key, value in options.items():
        if value is not None:
            cmd += ["--" + key.replace("_", "-"), str(value)]
    log("generating virtual dataset: " + " ".join(cmd[2:]))
    subprocess.run(cmd, check=True)
    return True


def _cache_key(root, what, params):
    """Features are cached under build/features, keyed by the content of every file of the
    dataset (a frame or clip replaced in place changes the key, whatever its size and mtime)
    and by the firmware code the features come from."""
    h = hashlib.sha256(repr((what, params)).encode())
    for folder, dirs, names in os.walk(root):
        dirs.sort()
        for name in sorted(names):
            path = os.path.join(folder, name)
            h.update(os.path.relpath(path, root).encode() + b"\0")
            with open(path, "rb") as f:
                h.update(hashlib.file_digest(f, "sha256").digest())
    h.update(features.code_fingerprint().encode())
    return os.path.join(CACHE, "%s-%s.npz" % (what, h.hexdigest()[:16]))


REFERENCE = {"on": False}       # --reference: models fed the difference from the unloaded sole


def force_data(ds, root, size=(30, 45), reference=None):
    """(x (N, H, W, 1) float32, y (N, 3) N, t_s (N,)) for every frame, features cached; with
    ``reference`` (default: ``REFERENCE["on"]``) the inputs are the firmware's difference from
    the dataset's unloaded-sole frames (``tools/train/reference.py``)."""
    x, y, t_s = _force_data(ds, root, size)
    if REFERENCE["on"] if reference is None else reference:
        x = ref_mod.apply(x, ref_mod.load_reference(root, size))
    return x, y, t_s


def unit_root(root, unit, purpose):
    """Dataset folder of another virtual unit next to ``root``: ``purpose`` "train" (extra
    training units) or "eval" (units the training never sees)."""
    base = root.rstrip("/")
    return "%s-unit%d" % (base, unit) if purpose == "eval" else "%s-train-unit%d" % (base, unit)


def extra_units(root, units, frames, seed, size=(30, 45)):
    """(x, y) of extra virtual training units, each ``frames`` frames (generated when absent)."""
    xs, ys = [], []
    for u in units:
        r = unit_root(root, u, "train")
        ensure_dataset(r, frames=frames, unit=u, clips_per_class=0, seed=seed + 1000 + u)
        x, y, _ = force_data(load(r), r, size)
        xs.append(x)
        ys.append(y)
    return xs, ys


def _force_data(ds, root, size=(30, 45)):
    path = _cache_key(root, "image", size)
    if os.path.exists(path):
        x = np.load(path)["x"]
    else:
        x = features.image_inputs(ds.read_frames(), width=size[1], height=size[0])
        os.makedirs(CACHE, exist_ok=True)
        np.savez(path, x=x)
    f = ds.frames
    y = np.stack([np.asarray(f[a], dtype=np.float64) for a in AXES], axis=1)
    return x, y, np.asarray(f["t_us"], dtype=np.float64) / 1e6


def terrain_data(ds, root):
    """(x (N, 13) raw mean MFCCs, y (N,) class index, labels)."""
    labels = list(ds.TERRAINS)
    path = _cache_key(root, "mfcc", None)
    if os.path.exists(path):
        x = np.load(path)["x"]
    else:
        x = features.audio_features([ds.read_clip(i) for i in range(len(ds.clips))])
        os.makedirs(CACHE, exist_ok=True)
        np.savez(path, x=x)
    y = np.array([labels.index(c["terrain"]) for c in ds.clips])
    return x, y, labels



def load(root):
    return dataset_mod.load(root)

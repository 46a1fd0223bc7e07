"""The tile-flow force input for training: virtual units rendered, features by the firmware's code.

A tile-flow force model (sidecar ``input.kind: "tile_flow"``, /work design of the seventh
session, ``reports/transfer.md``) is fed, per camera frame, the 48 tiles' (dx, dy) of one
Lucas-Kanade step against the paw's unloaded reference at 60x40 (6x8 tiles, margin 2): the
48 dx row by row, then the 48 dy. Here that input is computed the way the firmware computes it:

- the 240x160 frame is shrunk to 60x40 by ``board/lib/force.py`` ``shrink(img, 60, 40,
  area=True)`` (OpenMV ``image.scale(..., hint=image.AREA)``, emulated) through
  ``host_emulator.boardlib``;
- the reference R is the per-pixel integer mean of the K shrunk unloaded frames,
  ``R = (sum + K // 2) // K`` (as ``board/lib/reference.py`` rounds);
- the displacement is ``board/lib/tile_flow.py`` run on the emulated ulab when the firmware has
  it, else the host module ``tools/train/tile_flow.py`` (the same maths; :func:`backend` says
  which one a cache entry came from).

Units are rendered in memory with exactly the calls of ``python -m tools.virtual_paw dataset
--clips-per-class 0 --unit U --seed S --camera PRESET`` (:func:`render`; only the frames kept are
drawn, each from its own random stream, so a thinned trajectory costs what its kept frames
cost). Features are cached in ``build/tileflow/features`` keyed by the rendering's arguments and
the code they come from (:func:`fingerprint`).
"""
import glob
import hashlib
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BOARD = os.path.join(REPO, "board")
CACHE = os.path.join("build", "tileflow", "features")
WIDTH, HEIGHT = 60, 40
TILES = (6, 8)
MARGIN = 2
RIDGE = 1e-3
REFERENCE_FRAMES = 8
# input.reference.still: a take's frame is still when its RMS difference (DN) to the take's
# first frame at 60x40, at the frame's gain (the residual off its projection on the anchor,
# board/lib/take.py), is at most this; measured on the virtual walk (docs/tare.md,
# python -m tools.train.tare_still): no still frame of 33,068 per camera preset rejected
# (max 1.49 DN, paper), 0.21 DN to spare; at a touch-down it admits at most the first frame
STILL = 1.7
N_FEATURES = 2 * TILES[0] * TILES[1]
FEATURE_VERSION = 1
# set C' of reports/transfer.md ("More units at the same frame budget"): 96 units, 400 frames
# each thinned evenly from their 2,400-frame trajectory (seed U); none of them is an evaluation
# unit (20-27) or has a seed of a control trajectory (100-113)
TRAIN_UNITS = tuple(range(0, 20)) + tuple(range(28, 100)) + tuple(range(116, 120))
EVAL_UNITS = tuple(range(20, 28))
CONTROL_UNITS = (0, 1, 3, 5, 7, 9, 11, 13)
CONTROL_SEED_OFFSET = 100
# --pitch-units: extra training units (seeds from 200, clear of every set above) whose lattice
# pitch is drawn again in a given range (reports/transfer.md, "Per-paw transfer")
PITCH_UNIT_SEEDS = 200
PITCH_TAG = 0xBEEF


def log(msg):
    print("[tile-flow] " + msg, file=sys.stderr, flush=True)


def spec():
    """The sidecar's ``input`` object of a tile-flow force model."""
    return {"kind": "tile_flow", "shape": [1, N_FEATURES], "dtype": "float32",
            "resize": {"method": "area", "width": WIDTH, "height": HEIGHT},
            "tile_flow": {"tiles": list(TILES), "margin": MARGIN, "ridge": RIDGE},
            "reference": {"frames": REFERENCE_FRAMES, "still": STILL}}


def backend():
    """"board" when the firmware has ``board/lib/tile_flow.py`` (its code computes the
    displacement), else "host" (``tools/train/tile_flow.py``)."""
    return "board" if os.path.exists(os.path.join(BOARD, "lib", "tile_flow.py")) else "host"


def fingerprint():
    """SHA-256 (hex, 16) over the code the features come from: the firmware's resize and
    displacement, the host displacement, the emulated image and ulab, the virtual paw."""
    files = [os.path.join(BOARD, "lib", "force.py"), os.path.join(BOARD, "lib", "tile_flow.py"),
             os.path.join(REPO, "tools", "train", "tile_flow.py"), os.path.abspath(__file__)]
    files += sorted(glob.glob(os.path.join(REPO, "tools", "virtual_paw", "*.py")))
    files += sorted(glob.glob(os.path.join(REPO, "host_emulator", "openmv", "_*.py")))
    files += [os.path.join(REPO, "host_emulator", "openmv", "image.py")]
    files += sorted(glob.glob(os.path.join(REPO, "host_emulator", "openmv", "ulab", "*.py")))
    h = hashlib.sha256(("v%d" % FEATURE_VERSION).encode())
    for path in files:
        if os.path.exists(path):
            h.update(os.path.relpath(path, REPO).encode() + b"\0")
            with open(path, "rb") as f:
                h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()[:16]


_BOARD = {}


def _board(name):
    """Board module ``name`` from ``board/`` on one emulated device of profile 4.4."""
    from host_emulator import boardlib, runtime
    if "device" not in _BOARD:
        _BOARD["device"] = runtime.Device("4.4")
    return boardlib.load(name, flash=BOARD, device=_BOARD["device"])


def shrink(frames):
    """uint8 (N, 40, 60): frames (N, 160, 240) uint8 shrunk by the firmware's area resize."""
    from host_emulator.openmv import image
    from tools.features import _gray
    force = _board("force")
    out = np.empty((len(frames), HEIGHT, WIDTH), np.uint8)
    for i, fr in enumerate(frames):
        small = force.shrink(_gray(fr), WIDTH, HEIGHT, True)
        out[i] = np.asarray(image.pixels(small), dtype=np.uint8).reshape(HEIGHT, WIDTH)
    return out


def reference(small_frames):
    """R uint8 (40, 60): per-pixel ``(sum + K // 2) // K`` of K shrunk unloaded frames."""
    s = np.asarray(small_frames, dtype=np.int64)
    k = len(s)
    if k < 1:
        raise ValueError("tile_flow reference: no frames")
    return ((s.sum(axis=0) + k // 2) // k).astype(np.uint8)


class Flow:
    """Per-frame features (96,) float32 of shrunk frames against the reference taken from the
    K shrunk unloaded frames ``ref_frames`` (N, 40, 60) uint8: with the board's code
    (``TileFlow``: ``restart``, ``add`` K times, ``compute``), as the firmware takes it."""

    def __init__(self, ref_frames):
        self.kind = backend()
        self.ref = reference(ref_frames)
        if self.kind == "board":
            self._flow = _board("tile_flow").TileFlow(spec())
            self._flow.restart()
            for r in ref_frames:
                self._flow.add(np.ascontiguousarray(r, dtype=np.uint8).tobytes())
            if not self._flow.ready():
                raise ValueError("tile_flow: %d reference frames, the model needs %d"
                                 % (len(ref_frames), REFERENCE_FRAMES))
        else:
            from tools.train import tile_flow
            self._tf = tile_flow
            self._prep = tile_flow.prepare(self.ref, tiles=TILES, margin=MARGIN)

    def __call__(self, small):
        small = np.ascontiguousarray(small, dtype=np.uint8)
        if self.kind == "board":
            return np.asarray(self._flow.compute(small.tobytes()).tolist(), dtype=np.float32)
        dx, dy = self._tf.single(small, self._prep)
        return self._tf.features(dx, dy).astype(np.float32)


def features(small_frames, ref_frames):
    """(N, 96) float32 features of shrunk frames (N, 40, 60) against the reference taken from
    the shrunk unloaded frames ``ref_frames`` (K, 40, 60)."""
    flow = Flow(ref_frames)
    out = np.empty((len(small_frames), N_FEATURES), np.float32)
    for i, s in enumerate(small_frames):
        out[i] = flow(s)
    return out


def kept(trajectory, frames):
    """Indices of ``frames`` frames thinned evenly from a ``trajectory`` (every
    ``trajectory // frames``-th frame, as ``transfer_features.thin``); all when equal."""
    if frames < 1 or trajectory < frames or trajectory % frames:
        raise ValueError("tile_flow: %d frames do not thin a trajectory of %d evenly"
                         % (frames, trajectory))
    return np.arange(0, trajectory, trajectory // frames)[:frames]


def render(unit, trajectory, seed, preset="paper", index=None):
    """(frames uint8 (n, 160, 240), poses (n, 6), t_us (n,), unloaded frames uint8 (K, 160, 240))
    of unit ``unit``'s ``trajectory``-frame dataset trajectory with ``seed``, only the frames at
    ``index`` (default all), as ``tools.virtual_paw.generate`` draws them."""
    from tools.virtual_paw.camera import Camera
    from tools.virtual_paw.gait import dataset_poses
    from tools.virtual_paw.seeding import Streams
    camera = Camera(unit, preset=preset)
    t_us, poses = dataset_poses(trajectory, seed)
    index = np.arange(len(t_us)) if index is None else np.asarray(index)
    streams = Streams((int(seed), 1))
    imgs = np.empty((len(index), 160, 240), np.uint8)
    for k, i in enumerate(index):
        imgs[k] = camera.render(*poses[i], rng=streams.at(int(i)))
    refs = np.stack([camera.render(rng=np.random.default_rng([int(seed), 3, i]))
                     for i in range(REFERENCE_FRAMES)])
    return imgs, poses[index], t_us[index], refs


def pitch_unit(unit_seed, pitch):
    """``Unit(unit_seed)`` with its lattice pitch drawn again uniformly in ``pitch`` (lo, hi) px
    (its own stream) and the dot radius scaled with it (the drawn radius / pitch ratio kept);
    ``pitch`` None: the unit as drawn."""
    from tools.virtual_paw.unit import Unit
    u = Unit(unit_seed)
    if pitch is not None:
        ratio = u.dot_radius / u.lattice_pitch
        u.lattice_pitch = float(np.random.default_rng([PITCH_TAG, int(unit_seed)])
                                .uniform(pitch[0], pitch[1]))
        u.dot_radius = ratio * u.lattice_pitch
    return u


def unit(unit_seed, trajectory, frames, seed, preset="paper", pitch=None):
    """Dict ``x`` (frames, 96) float32, ``y`` (frames, 3) N, ``t_us``, ``ref`` (40, 60) uint8 of
    one rendered unit (cached); ``pitch`` (lo, hi): the unit of :func:`pitch_unit`."""
    key = "u%d_t%d_f%d_s%d_%s_%s" % (unit_seed, trajectory, frames, seed, preset, fingerprint())
    if pitch is not None:
        key = "u%d_p%g-%g_t%d_f%d_s%d_%s_%s" % (unit_seed, pitch[0], pitch[1], trajectory,
                                                frames, seed, preset, fingerprint())
    path = os.path.join(CACHE, key + ".npz")
    if os.path.exists(path):
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    t0 = time.time()
    imgs, poses, t_us, refs = render(pitch_unit(unit_seed, pitch), trajectory, seed, preset,
                                     kept(trajectory, frames))
    small_refs = shrink(refs)
    ref = reference(small_refs)
    x = features(shrink(imgs), small_refs)
    out = {"x": x, "y": poses[:, :3].astype(np.float64), "t_us": np.asarray(t_us), "ref": ref}
    os.makedirs(CACHE, exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez(tmp, **out)
    os.replace(tmp, path)
    log("unit %d (seed %d): %d of %d frames in %.1f s (%s code)"
        % (unit_seed, seed, frames, trajectory, time.time() - t0, backend()))
    return out


def units(seeds, trajectory, frames, seed_offset=0, preset="paper", desc="units", pitch=None):
    """[unit dicts] of several units, unit U rendered with seed U + ``seed_offset`` (and
    ``pitch``, as :func:`unit`), with a progress bar."""
    from tqdm.auto import tqdm
    return [unit(u, trajectory, frames, u + seed_offset, preset, pitch)
            for u in tqdm(list(seeds), desc=desc, unit="unit", leave=False)]


def dataset_features(ds, root):
    """(x (N, 96), y (N, 3), R) of a dataset folder (``tools/dataset``): its frames and its
    ``reference/`` frames of the unloaded sole (``DatasetError`` without them), shrunk and
    compared by the firmware's code; cached under build/tileflow/features by content."""
    from tools.train import reference as ref_mod
    from tools.train.inputs import _cache_key
    from tools.train.metrics import AXES
    key = os.path.basename(_cache_key(root, "tile_flow", (spec(), fingerprint())))
    path = os.path.join(CACHE, key)
    f = ds.frames
    y = np.stack([np.asarray(f[a], dtype=np.float64) for a in AXES], axis=1)
    if os.path.exists(path):
        with np.load(path) as z:
            return z["x"], y, z["ref"]
    small_refs = shrink(ref_mod.load_frames(root))
    ref = reference(small_refs)
    x = features(shrink(ds.read_frames()), small_refs)
    os.makedirs(CACHE, exist_ok=True)
    np.savez(path, x=x, ref=ref)
    return x, y, ref


def firmware_check(tflite_bytes, sidecar, unit_seed, trajectory, frames, preset="paper", n=16,
                   profiles=("4.4", "4.6")):
    """Run a tile-flow force model the firmware's way under the emulator: the sidecar read by
    ``board/lib/sidecar.py``, ``backend.Model``, ``force.estimator`` fed unit ``unit_seed``'s
    K unloaded frames (its reference) and then the first ``n`` kept frames, as camera images;
    compare its forces (N) with TFLM on this module's features of the same frames.
    Returns dict(max_abs_diff (N), module)."""
    from tools import features as features_mod
    from tools.tflm_reference import TFLM
    index = kept(trajectory, frames)[:n]
    imgs, _, _, refs = render(unit_seed, trajectory, unit_seed, preset, index)
    x = features(shrink(imgs), shrink(refs))
    s = sidecar["output"]["scaling"]
    lo, hi = np.asarray(s["min"]), np.asarray(s["max"])
    want = TFLM(tflite_bytes).predict(x) * (hi - lo) + lo
    return features_mod.compare_estimates(
        features_mod.firmware_estimates(tflite_bytes, sidecar, imgs, refs, profiles), want)

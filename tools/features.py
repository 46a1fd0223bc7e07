"""The one feature pipeline: model inputs computed by the firmware's own code.

Training must see exactly what the board feeds its models, so nothing here re-implements the
maths: the image resize is ``board/lib/force.py`` ``prepare`` (OpenMV ``Image.scale``,
nearest neighbour, emulated bit-exactly by ``host_emulator.openmv.image``), the impact window
comes from ``board/lib/detector.py`` and the MFCCs from ``board/lib/mfcc.py`` (run on the
emulator's ulab), all loaded through ``host_emulator.boardlib``.

    x = image_inputs(frames)            # uint8 (N, 160, 240) -> float32 (N, 30, 45, 1)
    f = audio_features(clips)           # int16 clips -> float32 (N, 13) mean MFCCs

Pixel scaling is ``x/255``, computed as ``pixel * (1.0f/255.0f)`` in float32, which is what
the OpenMV ``tf``/``ml`` image path feeds a float32 model (``docs/model_contract.md``,
``input.pixel_scale``);
:func:`firmware_force_check` runs an exported model through the emulator's ``tf`` (profile
4.4) and ``ml`` (4.6) shims on emulated images to confirm it.
"""
import functools
import hashlib
import json
import os
import shutil
import tempfile

import numpy as np

from host_emulator import boardlib, runtime

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOARD = os.path.join(REPO, "board")
FIRMWARE_FILES = ("lib/force.py", "lib/mfcc.py", "lib/detector.py", "lib/paw_config.py")
BLOCK = 512                 # audio callback block (samples), as the firmware's ring delivers
SCALE = np.float32(1.0) / np.float32(255.0)     # the tf/ml shims' pixel * (1.0f / 255.0f)
FEATURE_STRINGS = {"mel": "htk-linear-hz", "log": "10log10", "dct": "ortho"}


@functools.lru_cache(maxsize=None)
def _device(profile):
    return runtime.Device(profile)


def _board(name, profile="4.4"):
    """Board module ``name`` from ``board/`` on this module's emulated device of ``profile``,
    which becomes the current device (image and ulab shims act for the current device)."""
    return boardlib.load(name, flash=BOARD, device=_device(profile))


def code_fingerprint():
    """SHA-256 over the firmware files the features come from (for feature caches)."""
    h = hashlib.sha256()
    for rel in FIRMWARE_FILES:
        with open(os.path.join(BOARD, rel), "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def force_contract(width=45, height=30):
    """The ``input`` part of a force sidecar that ``force.prepare`` reads."""
    return {"input": {"shape": [1, height, width, 1], "dtype": "float32",
                      "resize": {"method": "nearest", "width": width, "height": height},
                      "pixel_scale": "x/255"}}


def _gray(frame):
    """An emulated GRAYSCALE ``image.Image`` holding a copy of ``frame`` (uint8 (160, 240))."""
    from host_emulator.openmv import image
    frame = np.ascontiguousarray(frame, dtype=np.uint8)
    return image.Image(frame.shape[1], frame.shape[0], image.GRAYSCALE,
                       buffer=bytearray(frame.tobytes()))


def image_inputs(frames, width=45, height=30, progress=True):
    """Force-model inputs float32 (N, height, width, 1) from uint8 frames (N, 160, 240): the
    firmware's ``force.prepare`` resize, then ``pixel / 255``."""
    from tqdm.auto import tqdm
    from host_emulator.openmv import image
    frames = np.asarray(frames)
    if frames.ndim != 3 or frames.dtype != np.uint8:
        raise ValueError("image_inputs: expected uint8 (N, H, W) frames, got %s %s"
                         % (frames.dtype, frames.shape))
    force = _board("force")
    contract = force_contract(width, height)
    out = np.empty((len(frames), height, width, 1), np.float32)
    for i in tqdm(range(len(frames)), desc="resizing frames (firmware code)", unit="frame",
                  disable=not progress or len(frames) < 500):
        small = force.prepare(_gray(frames[i]), contract)
        out[i, :, :, 0] = image.pixels(small)
    out *= SCALE
    return out


def mfcc_parameters():
    """The firmware's MFCC parameters (``mfcc.DEFAULTS``) plus the method strings, i.e. the
    ``features`` block of a terrain sidecar without ``standardise``."""
    params = dict(_board("mfcc").DEFAULTS)
    params.update(FEATURE_STRINGS)
    return params


def detector_settings():
    """The firmware's default detector settings (``paw_config`` defaults)."""
    cfg = _board("paw_config")
    return dict(cfg.DEFAULTS["detector"])


def impact_window(clip, detector, params):
    """(window int16 (params['window'],), onset sample, found) for one clip: the first onset the
    firmware's detector reports when the clip streams in blocks of 512 samples; the window starts
    ``pre_trigger`` before it. Without an onset the clip's loudest sample stands in."""
    from host_emulator.openmv.ulab import numpy as unp
    clip = np.asarray(clip, dtype=np.int16)
    onset = -1
    for first in range(0, len(clip) - BLOCK + 1, BLOCK):
        block = unp.array(clip[first:first + BLOCK].tolist(), dtype=unp.int16)
        onset = detector.process(block, first)
        if onset >= 0:
            break
    found = onset >= 0
    if not found:
        onset = int(np.argmax(np.abs(clip.astype(np.int32))))
    n = params["window"]
    start = min(max(0, onset - params["pre_trigger"]), max(0, len(clip) - n))
    window = clip[start:start + n]
    if len(window) < n:
        window = np.pad(window, (0, n - len(window)))
    return window, onset, found


def audio_features(clips, progress=True, return_onsets=False):
    """Mean MFCCs float32 (N, n_mfcc) of impact clips (int16 sequences), computed as the
    firmware does: its detector locates the impact, its window is cut, its MFCC code runs."""
    from tqdm.auto import tqdm
    detector_mod = _board("detector")
    mfcc = _board("mfcc")
    params = dict(mfcc.DEFAULTS)
    settings = detector_settings()
    rows, onsets = [], []
    for clip in tqdm(clips, desc="MFCCs (firmware code)", unit="clip", disable=not progress):
        det = detector_mod.Detector(**settings)
        window, onset, found = impact_window(clip, det, params)
        rows.append(np.asarray(mfcc.compute(window.tolist(), params), dtype=np.float32))
        onsets.append((onset, found))
    x = np.stack(rows) if rows else np.zeros((0, params["n_mfcc"]), np.float32)
    return (x, onsets) if return_onsets else x


def firmware_estimates(tflite_bytes, sidecar, frames, reference_frames=(),
                       profiles=("4.4", "4.6")):
    """Forces (N) of a force model run the firmware's way under the emulator: the sidecar read
    by ``board/lib/sidecar.py``, ``backend.Model``, ``force.estimator`` (pixels or tile flow)
    fed ``reference_frames`` first (its capture of the unloaded sole), then ``frames``, as
    camera images. Returns [(backend generation, (n, 3) array)] per profile."""
    flash = tempfile.mkdtemp(prefix="paw_flash_")
    try:
        shutil.copytree(os.path.join(BOARD, "lib"), os.path.join(flash, "lib"))
        os.makedirs(os.path.join(flash, "models"))
        with open(os.path.join(flash, "models", "force.tflite"), "wb") as f:
            f.write(tflite_bytes)
        with open(os.path.join(flash, "models", "force.json"), "w") as f:
            json.dump(sidecar, f)
        out = []
        for profile in profiles:
            dev = runtime.Device(profile)
            contract = boardlib.load("sidecar", flash=flash, device=dev).read(
                "models/force.json", "force")
            backend = boardlib.load("backend", flash=flash, device=dev)
            est = boardlib.load("force", flash=flash, device=dev).estimator(
                contract, backend.Model(contract))
            for rf in reference_frames:
                est.estimate(_gray(rf))
            got = np.array([list(est.estimate(_gray(fr))) for fr in frames], dtype=np.float64)
            out.append((backend.GENERATION, got))
        return out
    finally:
        shutil.rmtree(flash, ignore_errors=True)


def compare_estimates(runs, want):
    """dict(max_abs_diff, module) of :func:`firmware_estimates`' ``runs`` against ``want``."""
    return {"max_abs_diff": max(float(np.max(np.abs(got - want))) for _, got in runs),
            "module": "/".join(gen for gen, _ in runs)}


def firmware_force_check(tflite_bytes, frames, expected_inputs, size, profiles=("4.4", "4.6"),
                         reference=None, reference_frames=()):
    """Run a pixel force model the firmware's way (:func:`firmware_estimates`, output scaling
    0..1) on emulated images of ``frames`` and compare its outputs with TFLM on
    ``expected_inputs`` (what training used). With ``reference`` (the sidecar's
    ``input.reference``), the estimator is fed ``reference_frames`` first (its boot capture of
    the unloaded sole) and then ``frames``. Returns dict(max_abs_diff, module)."""
    from tools.tflm_reference import TFLM, sha256
    h, w = size
    sidecar = dict(force_contract(w, h), contract=1, task="force", model="force.tflite",
                   sha256=sha256(tflite_bytes), provenance={},
                   output={"names": ["fx", "fy", "fz"], "units": "N",
                           "scaling": {"min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]}})
    if reference is not None:
        sidecar["input"]["reference"] = reference
    runs = firmware_estimates(tflite_bytes, sidecar, frames,
                              reference_frames if reference is not None else (), profiles)
    return compare_estimates(runs, TFLM(tflite_bytes).predict(expected_inputs))

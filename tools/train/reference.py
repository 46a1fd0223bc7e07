"""The firmware's reference-frame input (``board/lib/reference.py``) computed on the host.

A force model whose sidecar has ``input.reference`` = ``{"frames": K, "offset": 128}`` is fed
``clamp(pixel - R + 128, 0, 255) / 255`` where R is the rounded mean of the first K shrunk frames
after boot (the unloaded sole): ``R = (sum + K // 2) // K`` in integers, as the firmware does.
Training inputs are made by the same function (:func:`apply`), so they equal the deployed ones;
``tests/test_fw_reference.py`` checks the two against each other under the emulator.
"""
import os

import numpy as np

FRAMES = 8              # reference frames the firmware averages at boot (0.19 s at 43 FPS)
OFFSET = 128


def spec(frames=FRAMES):
    """The sidecar's ``input.reference`` object."""
    return {"frames": int(frames), "offset": OFFSET}


def from_inputs(x):
    """Reference R (H, W) int32 from K model inputs ``x`` (K, H, W[, 1]) float32 = pixel/255 of
    shrunk frames of the unloaded sole."""
    px = to_pixels(x)
    k = len(px)
    if k < 1:
        raise ValueError("reference: no frames")
    return (px.sum(axis=0, dtype=np.int64) + k // 2) // k


def to_pixels(x):
    """Pixels 0..255 (int32) back from model inputs pixel * (1/255) in float32 (exact)."""
    return np.rint(np.asarray(x, np.float32) * np.float32(255.0)).astype(np.int32)


def apply(x, ref):
    """Model inputs (same shape as ``x``, float32) for frames ``x`` = pixel/255 against ``ref``
    (H, W) or (H, W, 1)."""
    px = to_pixels(x)
    r = np.asarray(ref).reshape(px.shape[1:])
    d = np.clip(px - r + OFFSET, 0, 255).astype(np.float32)
    return d * (np.float32(1.0) / np.float32(255.0))


def frames_dir(root):
    return os.path.join(root, "reference")


def load_frames(root):
    """uint8 (K, 160, 240): the first :data:`FRAMES` ``reference/*.png`` of a dataset (the
    unloaded sole). ``DatasetError`` naming the folder when there are none or they are not
    240x160."""
    from PIL import Image
    from tools.dataset import DatasetError
    folder = frames_dir(root)
    names = (sorted(n for n in os.listdir(folder) if n.endswith(".png"))
             if os.path.isdir(folder) else [])
    if not names:
        raise DatasetError("%s: no reference frames (PNG of the unloaded sole, 240x160 gray); a "
                           "model with input.reference needs them (docs/dataset_format.md)"
                           % folder)
    frames = [np.asarray(Image.open(os.path.join(folder, n)).convert("L")) for n in names[:FRAMES]]
    for n, f in zip(names, frames):
        if f.shape != (160, 240):
            raise DatasetError("%s: %s is %dx%d, reference frames must be 240x160"
                               % (folder, n, f.shape[1], f.shape[0]))
    return np.stack(frames)


def load_reference(root, size):
    """Reference R (H, W) for a dataset: its reference frames shrunk by the firmware's own code."""
    from tools import features
    x = features.image_inputs(load_frames(root), width=size[1], height=size[0], progress=False)
    return from_inputs(x)


def firmware_check(tflite_bytes, ref_frames, frames, expected_inputs, size,
                   profiles=("4.4", "4.6")):
    """Run a reference force model the firmware's way under the emulator: sidecar with
    ``input.reference`` read by ``board/lib/sidecar.py``, ``backend.Model``,
    ``force.ForceEstimator`` fed the reference frames first (its boot capture) and then
    ``frames``; compare its outputs with TFLM on ``expected_inputs`` (what training used).
    Returns dict(max_abs_diff, module) (``features.firmware_force_check``)."""
    from tools import features
    return features.firmware_force_check(tflite_bytes, frames, expected_inputs, size, profiles,
                                         reference=spec(len(ref_frames)),
                                         reference_frames=ref_frames)

"""Write a virtual-paw dataset (``python -m tools.virtual_paw dataset``).

Frames: :func:`tools.virtual_paw.gait.dataset_poses` (walking stance and rig sweeps, time
ordered) rendered by the unit's camera with sensor noise; ``reference/``: 8 frames of the
unloaded sole (the firmware's boot reference for models with ``input.reference``). Clips:
``clips_per_class`` 1-s clips per terrain, one impact each at a random time in 0.2..0.6 s,
with the unit's microphone gain. Each frame and clip has its own random stream derived from
``seed``, so the same arguments give the same bytes.
"""
import numpy as np
from tqdm import tqdm

from tools.dataset import TERRAINS, DatasetWriter
from tools.virtual_paw import microphone, rig as rig_mod
from tools.virtual_paw.camera import Camera
from tools.virtual_paw.gait import dataset_poses
from tools.virtual_paw.seeding import Streams

DEFAULT_FRAMES = 18000
DEFAULT_CLIPS_PER_CLASS = 47
GENERATOR_VERSION = 2           # 2: reference/ frames of the unloaded sole
REFERENCE_FRAMES = 8            # what the firmware averages at boot (tools/train/reference.py)


def acoustics_names(acoustics):
    """The presets of an ``acoustics`` argument: None or "default" -> ("default",), "paper",
    or several joined by "+" ("paper+default": the clips once per preset, in that order);
    ``ValueError`` in one line naming an unknown or repeated one."""
    names = tuple((acoustics or "default").split("+"))
    for name in names:
        if name not in microphone.ACOUSTICS:
            raise ValueError("acoustics preset %r of %r: not one of %s (several joined by +)"
                             % (name, acoustics, ", ".join(microphone.ACOUSTICS)))
    if len(set(names)) != len(names):
        raise ValueError("acoustics %r: a preset named twice" % (acoustics,))
    return names


def generate(out, frames=DEFAULT_FRAMES, clips_per_class=DEFAULT_CLIPS_PER_CLASS, unit=0, seed=0,
             progress=True, force=False, spread=None, patches=None, patch_octaves=None,
             camera=None, acoustics=None, rig=None):
    """Write the dataset to directory ``out``; returns the number of (frames, clips) written.
    ``out`` must be new or empty; ``force`` replaces a dataset there (``DatasetError`` else).
    ``camera``: a preset of :data:`tools.virtual_paw.camera.PRESETS` (default: the shipped
    paw's). ``acoustics``: "paper" takes ``spread``, ``patches`` and ``patch_octaves`` from
    :data:`tools.virtual_paw.microphone.CALIBRATED` (those three must then be None); None or
    "default" the module's defaults; several presets joined by "+" (``"paper+default"``, as
    ``make train``'s terrain dataset) write each terrain's ``clips_per_class`` clips once per
    preset, the presets in that order, each clip drawn from the stream a one-preset dataset of
    the same seed gives it (so each half's clips are that dataset's), with the columns
    ``acoustics`` and ``patch`` (-1 where the preset has one patch). ``rig``: a preset of
    :data:`tools.virtual_paw.rig.PRESETS`, the labels as that rig records them (default: the
    true force); the frames are rendered from the true force either way."""
    names = acoustics_names(acoustics)
    mixed = len(names) > 1
    if mixed and (spread, patches, patch_octaves) != (None, None, None):
        raise ValueError("acoustics %r sets spread, patches and patch octaves itself" % acoustics)
    if acoustics == "paper":
        if (spread, patches, patch_octaves) != (None, None, None):
            raise ValueError("acoustics 'paper' sets spread, patches and patch octaves itself")
        spread, patches, patch_octaves = microphone.CALIBRATED
    preset = camera or "default"
    rig = rig or "default"
    if rig not in rig_mod.PRESETS:
        raise ValueError("rig preset %r: not one of %s" % (rig, ", ".join(rig_mod.PRESETS)))
    camera = Camera(unit, preset=preset)
    extra = {"unit_seed": int(unit), "seed": int(seed), "source": "virtual_paw",
             "provenance": {"generator": "tools.virtual_paw",
                            "generator_version": GENERATOR_VERSION,
                            "frames": int(frames), "clips_per_class": int(clips_per_class),
                            "spread": microphone.SPREAD if spread is None else float(spread),
                            "unit": camera.unit.describe()}}
    n_patches = microphone.PATCHES if patches is None else int(patches)
    if mixed:       # each preset's values; no single spread
        del extra["provenance"]["spread"]
        extra["provenance"]["acoustics"] = "+".join(names)
        extra["provenance"]["acoustics_presets"] = {
            n: dict(zip(("spread", "patches", "patch_octaves"), microphone.ACOUSTICS[n]))
            for n in names}
    elif n_patches > 1:       # (absent when 1: the default dataset's manifest is as before)
        extra["provenance"]["patches"] = n_patches
        extra["provenance"]["patch_octaves"] = (microphone.PATCH_OCTAVES if patch_octaves is None
                                                else float(patch_octaves))
    if acoustics == "paper":    # (absent otherwise: the default dataset's manifest is as before)
        extra["provenance"]["acoustics"] = "paper"
    if preset != "default":     # (absent for the default camera: its manifest is as before)
        extra["provenance"]["camera"] = {"preset": preset, "noise_gain": camera.noise_gain}
    if rig != "default":        # (absent for the default rig: its manifest is as before)
        extra["provenance"]["rig"] = dict(rig_mod.PRESETS[rig], preset=rig)
    t_us, poses = dataset_poses(frames, seed)
    labels = rig_mod.measured(poses, seed, rig)
    with DatasetWriter(out, extra, force=force) as writer:
        bar = tqdm(total=len(t_us) + clips_per_class * len(TERRAINS) * len(names),
                   desc="virtual paw dataset", unit="item", disable=not progress)
        streams = Streams((int(seed), 1))      # default_rng([seed, 1, i]), cheaply
        for i in range(len(t_us)):
            img = camera.render(*poses[i], rng=streams.at(i))
            writer.add_frame(int(t_us[i]), img, *labels[i])
            bar.update()
        if mixed:
            settings = [(n, {"acoustics": n}, (microphone.SPREAD, None, None) if n == "default"
                         else microphone.ACOUSTICS[n]) for n in names]
        else:
            settings = [(None, {}, (microphone.SPREAD if spread is None else spread, patches,
                                    patch_octaves))]
        for _, columns, setting in settings:
            for k in range(clips_per_class):
                for c, terrain in enumerate(TERRAINS):
                    rng = np.random.default_rng([int(seed), 2, c, k])
                    with microphone.spread(*setting):
                        samples, info = microphone.clip(terrain, rng, gain=camera.unit.mic_gain)
                    if mixed:
                        info = dict(info, patch=info.get("patch", -1), **columns)
                    writer.add_clip(terrain, samples, **info)
                    bar.update()
        bar.close()
    write_reference(out, camera, seed)
    return len(t_us), clips_per_class * len(TERRAINS) * len(names)


def write_reference(out, camera, seed, n=REFERENCE_FRAMES):
    """``out/reference/NNNNNN.png``: ``n`` noisy frames of the unloaded sole (zero force), what
    the firmware captures at boot for a model with ``input.reference`` (docs/dataset_format.md)."""
    import os
    from PIL import Image
    folder = os.path.join(out, "reference")
    os.makedirs(folder, exist_ok=True)
    for i in range(n):
        img = camera.render(rng=np.random.default_rng([int(seed), 3, i]))
        Image.fromarray(img).save(os.path.join(folder, "%06d.png" % i))

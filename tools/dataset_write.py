"""The writer of the TRACE Paw dataset (docs/dataset_format.md): :func:`check_target` says
whether a dataset may be written somewhere, :class:`DatasetWriter` writes one incrementally
(or appends to one, validated as ``tools.dataset_read.load`` does)."""
import csv
import json
import math
import os
import wave

import numpy as np
from PIL import Image

from tools.dataset_read import (FORMAT, FRAME_COLUMNS, FRAME_SIZE, OWNED, SAMPLE_RATE,
                                TERRAINS, UNITS, VERSION, DatasetError, _load_clips,
                                _load_frames, _load_manifest, _read_csv)


def check_target(root, append=False, force=False, hint="--append adds to it, --force replaces it"):
    """Raise :class:`DatasetError` unless a dataset may be written at ``root``: a new or empty
    directory; an existing dataset only with ``append`` (add to it) or ``force`` (replace it).
    The CLIs call it before they open any device, the writer again when it starts; ``hint``
    says how the caller's user appends or replaces."""
    root = os.fspath(root)
    if os.path.exists(root) and not os.path.isdir(root):
        raise DatasetError("%s: is a file, not a dataset directory" % root)
    if append:
        if not os.path.isfile(os.path.join(root, "manifest.json")):
            raise DatasetError("%s: manifest missing (is %s a dataset directory?); nothing to "
                               "append to" % (os.path.join(root, "manifest.json"), root))
        return
    if os.path.isdir(root) and os.listdir(root) and not force:
        if os.path.exists(os.path.join(root, "manifest.json")):
            raise DatasetError("%s: a dataset is already there; %s" % (root, hint))
        raise DatasetError("%s: not empty; write the dataset to a new directory (or --force)"
                           % root)
    parent = os.path.dirname(os.path.abspath(root))
    if not os.path.isdir(parent):
        raise DatasetError("%s: its parent directory %s does not exist" % (root, parent))
    if not os.access(parent if not os.path.isdir(root) else root, os.W_OK):
        raise DatasetError("%s: not writable" % root)


class DatasetWriter:
    """Writes a dataset directory incrementally.

    ``manifest_extra`` goes into the manifest (``unit_seed``, ``seed``, ``source``,
    ``provenance``, ...). Call :meth:`flush` regularly (the rig: every second) so a crash loses
    at most the rows since the last flush; :meth:`close` flushes and closes.

    ``append=True`` opens an existing dataset (validated as :func:`load` does) and adds to it:
    new frames must come later than its last one, new clips need its clip columns, numbering
    goes on, and the manifest keeps its fields and counts on. ``manifest_extra`` must agree with
    the manifest's ``source`` and ``unit_seed`` (the error names both); it is recorded under
    ``appended`` (one entry per session).

    Without ``append`` the directory must be new or empty; ``force=True`` replaces a dataset
    that is there (its files only). Nothing is ever overwritten silently (:func:`check_target`).
    """

    def __init__(self, root, manifest_extra=None, append=False, force=False):
        self.root = os.fspath(root)
        self.manifest_extra = dict(manifest_extra or {})
        self._manifest = None
        self._last_t = None
        self._clip_extra = None
        self._n_frames = 0
        self._per_terrain = {t: 0 for t in TERRAINS}
        check_target(self.root, append=append, force=force)
        mode = "w"
        if append:
            self._open_existing()
            mode = "a"
        try:
            if force and not append:
                _remove_owned(self.root)
            os.makedirs(os.path.join(self.root, "frames"), exist_ok=True)
            os.makedirs(os.path.join(self.root, "clips"), exist_ok=True)
            self._frames_f = open(os.path.join(self.root, "frames.csv"), mode, newline="")
            self._frames = csv.writer(self._frames_f, lineterminator="\n")
            self._clips_f = open(os.path.join(self.root, "clips.csv"), mode, newline="")
            self._clips = csv.writer(self._clips_f, lineterminator="\n")
            if not append:
                self._frames.writerow(FRAME_COLUMNS)
                self._clips.writerow(("clip", "terrain"))
            self._write_manifest()
        except OSError as e:
            raise DatasetError("%s: cannot write the dataset there (%s)"
                               % (self.root, e.strerror or e)) from None

    def _open_existing(self):
        manifest = _load_manifest(self.root)
        frames = _load_frames(self.root)
        clips_path, header, _ = _read_csv(self.root, "clips.csv")
        clips = _load_clips(self.root)
        where = os.path.join(self.root, "manifest.json")
        source = self.manifest_extra.get("source", manifest["source"])
        if source != manifest["source"]:
            raise DatasetError("%s: source is %r, cannot append %r data"
                               % (where, manifest["source"], source))
        unit = self.manifest_extra.get("unit_seed")
        if unit is not None and manifest.get("unit_seed") is not None and \
                unit != manifest["unit_seed"]:
            raise DatasetError("%s: unit_seed is %r, cannot append data of unit_seed %r (another "
                               "paw: record it to its own dataset)"
                               % (where, manifest["unit_seed"], unit))
        self._manifest = manifest
        self._n_frames = len(frames["t_us"])
        self._last_t = int(frames["t_us"][-1]) if self._n_frames else None
        if clips:
            self._clip_extra = tuple(header[2:])
        for c in clips:
            self._per_terrain[c["terrain"]] += 1

    def _free_name(self, pattern, k):
        while os.path.exists(os.path.join(self.root, pattern % k)):
            k += 1
        return pattern % k, k

    def add_frame(self, t_us, image, fx, fy, fz, roll, pitch, yaw):
        """Store one frame (uint8 (160, 240)) and its row; returns the frame's relative path."""
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.shape != (FRAME_SIZE[1], FRAME_SIZE[0]):
            raise ValueError("frame %d: expected uint8 (160, 240), got %s %s"
                             % (self._n_frames, image.dtype, image.shape))
        values = (fx, fy, fz, roll, pitch, yaw)
        for name, v in zip(FRAME_COLUMNS[2:], values):
            if not math.isfinite(v):
                raise ValueError("frame %d: field %s is not finite (%r)"
                                 % (self._n_frames, name, v))
        if self._last_t is not None and int(t_us) <= self._last_t:
            raise ValueError("frame %d: t_us %d does not come after the previous frame's %d"
                             % (self._n_frames, int(t_us), self._last_t))
        name, _ = self._free_name("frames/%06d.png", self._n_frames)
        Image.fromarray(image).save(os.path.join(self.root, name), compress_level=6)
        self._last_t = int(t_us)
        self._frames.writerow([int(t_us), name] + ["%.4f" % v for v in values])
        self._n_frames += 1
        return name

    def add_clip(self, terrain, samples, sample_rate=SAMPLE_RATE, **extra_columns):
        """Store one int16 mono clip and its label row; returns the clip's relative path."""
        if terrain not in TERRAINS:
            raise ValueError("unknown terrain %r (expected one of %s)"
                             % (terrain, ", ".join(TERRAINS)))
        if sample_rate != SAMPLE_RATE:
            raise ValueError("sample_rate %r: the format stores %d Hz" % (sample_rate, SAMPLE_RATE))
        samples = np.asarray(samples)
        if samples.dtype != np.int16 or samples.ndim != 1:
            raise ValueError("clip samples must be 1-D int16, got %s %s"
                             % (samples.dtype, samples.shape))
        keys = tuple(sorted(extra_columns))
        if self._clip_extra is None:          # first clip: its extras complete the header
            self._clip_extra = keys
            self._clips_f.seek(0)
            self._clips_f.truncate()
            self._clips.writerow(("clip", "terrain") + keys)
        elif keys != self._clip_extra:
            raise ValueError("clip extra columns %s differ from the first clip's %s"
                             % (keys, self._clip_extra))
        name, _ = self._free_name("clips/" + terrain + "_%04d.wav", self._per_terrain[terrain])
        with wave.open(os.path.join(self.root, name), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(SAMPLE_RATE)
            w.writeframes(samples.astype("<i2").tobytes())
        self._clips.writerow([name, terrain] + [extra_columns[k] for k in keys])
        self._per_terrain[terrain] += 1
        return name

    def _write_manifest(self):
        if self._manifest is not None:      # appending: the existing manifest, one more session
            manifest = dict(self._manifest)
            manifest["appended"] = list(manifest.get("appended", [])) + [self.manifest_extra]
        else:
            manifest = {"format": FORMAT, "version": VERSION, "units": UNITS,
                        "frame_size": list(FRAME_SIZE), "sample_rate": SAMPLE_RATE,
                        "unit_seed": None, "seed": None, "source": "rig", "provenance": {}}
            manifest.update(self.manifest_extra)
        manifest["counts"] = {"frames": self._n_frames, "clips": sum(self._per_terrain.values()),
                              "clips_per_terrain": dict(self._per_terrain)}
        path = os.path.join(self.root, "manifest.json")
        with open(path + ".tmp", "w") as f:
            json.dump(manifest, f, indent=2, sort_keys=True)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(path + ".tmp", path)

    def flush(self):
        """Flush and fsync both CSVs, then rewrite the manifest (atomically)."""
        for f in (self._frames_f, self._clips_f):
            f.flush()
            os.fsync(f.fileno())
        self._write_manifest()

    def close(self):
        """Flush and close; the directory is then a complete dataset."""
        self.flush()
        self._frames_f.close()
        self._clips_f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _remove_owned(root):
    import shutil
    for name in OWNED:
        path = os.path.join(root, name)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        elif os.path.lexists(path):
            os.remove(path)


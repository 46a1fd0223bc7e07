"""The TRACE Paw dataset format (docs/dataset_format.md) and its reader: :func:`load`
validates all of a dataset directory and raises :class:`DatasetError` naming the file, row
and field; :class:`Dataset` reads its frames and clips. The writer is
``tools/dataset_write.py``; ``tools.dataset`` offers both."""
import csv
import json
import math
import os
import wave

import numpy as np
from PIL import Image

from tools.pawlink.protocol import P as _wire

FORMAT = "trace-paw-dataset"
VERSION = 1
TERRAINS = tuple(_wire.TERRAIN_LABELS)     # the firmware's default labels (board/lib/protocol.py)
FRAME_COLUMNS = ("t_us", "frame", "fx", "fy", "fz", "roll", "pitch", "yaw")
FRAME_SIZE = (240, 160)           # width, height
SAMPLE_RATE = 16000
UNITS = {"force": "N", "angles": "deg", "t_us": "microseconds", "audio": "16-bit PCM"}
SOURCES = ("virtual_paw", "rig")
#: the shortest clip training can use: the terrain feature window (``board/lib/mfcc.py``
#: DEFAULTS["window"], 62.5 ms) must fit in it
MIN_CLIP_SAMPLES = 1000
#: what a dataset directory is made of: ``force=True`` replaces these, nothing else
OWNED = ("manifest.json", "frames.csv", "clips.csv", "frames", "clips")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class DatasetError(ValueError):
    """A malformed dataset; the message names the file and the row / field at fault."""


def _read_csv(root, name):
    path = os.path.join(root, name)
    if not os.path.isfile(path):
        raise DatasetError("%s: file missing" % path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as e:
        raise DatasetError("%s: not UTF-8 text (byte %d)" % (path, e.start)) from None
    except csv.Error as e:
        raise DatasetError("%s: not a CSV file (%s)" % (path, e)) from None
    except OSError as e:
        raise DatasetError("%s: cannot be read (%s)" % (path, e.strerror or e)) from None
    if not rows:
        raise DatasetError("%s: empty (no header)" % path)
    return path, rows[0], rows[1:]


def _member(root, name, where, what):
    """``root/name`` for a file a CSV row names; the name must be a relative path inside."""
    if not name:
        raise DatasetError("%s: empty (no %s file named)" % (where, what))
    norm = os.path.normpath(name)
    if os.path.isabs(name) or norm == ".." or norm.startswith(".." + os.sep):
        raise DatasetError("%s: %r is outside the dataset directory" % (where, name))
    return os.path.join(root, name)


def _check_png(path, where):
    try:
        with open(path, "rb") as f:
            head = f.read(26)
    except FileNotFoundError:
        raise DatasetError("%s: frame file missing: %s" % (where, path)) from None
    except OSError as e:
        raise DatasetError("%s: %s cannot be read (%s)" % (where, path, e.strerror or e)) \
            from None
    if head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise DatasetError("%s: %s is not a PNG file" % (where, path))
    w, h = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    if (w, h) != FRAME_SIZE:
        raise DatasetError("%s: %s is %dx%d, expected %dx%d" % ((where, path, w, h) + FRAME_SIZE))
    if head[24] != 8 or head[25] != 0:
        raise DatasetError("%s: %s is not 8-bit grayscale (bit depth %d, colour type %d)"
                           % (where, path, head[24], head[25]))


def _check_wav(path, where):
    try:
        with wave.open(path, "rb") as w:
            fmt = (w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes())
    except FileNotFoundError:
        raise DatasetError("%s: clip file missing: %s" % (where, path)) from None
    except (wave.Error, EOFError) as e:
        raise DatasetError("%s: %s is not a PCM WAV file (%s)" % (where, path, e)) from None
    except OSError as e:
        raise DatasetError("%s: %s cannot be read (%s)" % (where, path, e.strerror or e)) \
            from None
    if fmt[:3] != (1, 2, SAMPLE_RATE):
        raise DatasetError("%s: %s is %d channel(s), %d-bit, %d Hz; expected mono 16-bit %d Hz"
                           % (where, path, fmt[0], 8 * fmt[1], fmt[2], SAMPLE_RATE))
    if fmt[3] == 0:
        raise DatasetError("%s: %s has no samples" % (where, path))
    if fmt[3] < MIN_CLIP_SAMPLES:
        raise DatasetError("%s: %s has %d samples (%.1f ms); a clip needs at least %d, the "
                           "terrain feature window" % (where, path, fmt[3], fmt[3] / 16.0,
                                                       MIN_CLIP_SAMPLES))


class Dataset:
    """A loaded, validated dataset (see :func:`load`)."""

    TERRAINS = TERRAINS

    def __init__(self, root, manifest, frames, clips):
        self.root = root
        self.manifest = manifest
        self.frames = frames
        self.clips = clips

    def __len__(self):
        return len(self.frames["t_us"])

    def read_frames(self, indices=None, progress=None):
        """Frames as uint8 (N, 160, 240); all of them without ``indices``.

        A progress bar is shown for reads of more than 2,000 frames unless ``progress=False``.
        """
        idx = range(len(self)) if indices is None else np.asarray(indices, dtype=np.intp).ravel()
        out = np.empty((len(idx), FRAME_SIZE[1], FRAME_SIZE[0]), np.uint8)
        it = enumerate(idx)
        if progress or (progress is None and len(idx) > 2000):
            from tqdm import tqdm
            it = tqdm(it, total=len(idx), desc="reading frames", unit="frame")
        for k, i in it:
            path = os.path.join(self.root, self.frames["frame"][i])
            try:
                with Image.open(path) as im:
                    a = np.asarray(im)
            except (OSError, SyntaxError, ValueError) as e:     # PIL: a corrupt body
                raise DatasetError("frames.csv: row %d, field frame: %s cannot be decoded (%s)"
                                   % (i + 1, path, e)) from None
            if a.shape != out.shape[1:] or a.dtype != np.uint8:
                raise DatasetError("frames.csv: row %d, field frame: %s decodes to %s %s, "
                                   "expected uint8 (160, 240)" % (i + 1, path, a.dtype, a.shape))
            out[k] = a
        return out

    def read_clip(self, i):
        """Samples of clip ``i`` as int16 (n,)."""
        path = os.path.join(self.root, self.clips[i]["clip"])
        try:
            with wave.open(path, "rb") as w:
                return np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.int16)
        except (OSError, wave.Error, EOFError) as e:
            raise DatasetError("clips.csv: row %d, field clip: %s cannot be read (%s)"
                               % (i + 1, path, e)) from None


def _load_manifest(root):
    path = os.path.join(root, "manifest.json")
    if not os.path.isfile(path):
        raise DatasetError("%s: manifest missing (is %s a dataset directory?)" % (path, root))
    try:
        with open(path, encoding="utf-8") as f:
            manifest = json.load(f)
    except ValueError as e:         # UnicodeDecodeError included
        raise DatasetError("%s: not valid JSON (%s)" % (path, e)) from None
    except OSError as e:
        raise DatasetError("%s: cannot be read (%s)" % (path, e.strerror or e)) from None
    if not isinstance(manifest, dict):
        raise DatasetError("%s: top level must be an object, not %s"
                           % (path, type(manifest).__name__))
    expected = {"format": FORMAT, "version": VERSION, "sample_rate": SAMPLE_RATE,
                "frame_size": list(FRAME_SIZE)}
    for field, want in expected.items():
        if manifest.get(field) != want:
            raise DatasetError("%s: field %s is %r, expected %r"
                               % (path, field, manifest.get(field, "<missing>"), want))
    if manifest.get("source") not in SOURCES:
        raise DatasetError("%s: field source is %r, expected one of %s"
                           % (path, manifest.get("source", "<missing>"), ", ".join(SOURCES)))
    return manifest


def _load_frames(root):
    path, header, rows = _read_csv(root, "frames.csv")
    if tuple(header) != FRAME_COLUMNS:
        raise DatasetError("%s: header is %s, expected %s" % (path, ",".join(header),
                                                            ",".join(FRAME_COLUMNS)))
    t_us = np.empty(len(rows), np.int64)
    values = np.empty((len(rows), 6), np.float64)
    names = []
    for r, row in enumerate(rows, 1):
        where = "%s: row %d" % (path, r)
        if len(row) != len(FRAME_COLUMNS):
            raise DatasetError("%s: %d fields, expected %d" % (where, len(row), len(FRAME_COLUMNS)))
        try:
            t_us[r - 1] = int(row[0])
        except ValueError:
            raise DatasetError("%s, field t_us: not an integer (%r)" % (where, row[0][:40])) \
                from None
        except OverflowError:
            raise DatasetError("%s, field t_us: %s is out of range (64-bit microseconds)"
                               % (where, row[0][:40])) from None
        for c in range(6):
            field = FRAME_COLUMNS[2 + c]
            try:
                v = float(row[2 + c])
            except ValueError:
                raise DatasetError("%s, field %s: not a number (%r)"
                                   % (where, field, row[2 + c])) from None
            if not math.isfinite(v):
                raise DatasetError("%s, field %s: not finite (%r)" % (where, field, row[2 + c]))
            values[r - 1, c] = v
        _check_png(_member(root, row[1], "%s, field frame" % where, "frame"),
                   "%s, field frame" % where)
        names.append(row[1])
    bad = np.flatnonzero(np.diff(t_us) <= 0)
    if len(bad):
        raise DatasetError("%s: row %d, field t_us: %d does not increase (previous row %d)"
                           % (path, bad[0] + 2, t_us[bad[0] + 1], t_us[bad[0]]))
    frames = {"t_us": t_us, "frame": names}
    for c, field in enumerate(FRAME_COLUMNS[2:]):
        frames[field] = values[:, c].copy()
    return frames


def _load_clips(root):
    path, header, rows = _read_csv(root, "clips.csv")
    if tuple(header[:2]) != ("clip", "terrain"):
        raise DatasetError("%s: header must start with clip,terrain (got %s)"
                           % (path, ",".join(header)))
    clips = []
    for r, row in enumerate(rows, 1):
        where = "%s: row %d" % (path, r)
        if len(row) != len(header):
            raise DatasetError("%s: %d fields, expected %d" % (where, len(row), len(header)))
        if row[1] not in TERRAINS:
            raise DatasetError("%s, field terrain: unknown terrain %r (expected one of %s)"
                               % (where, row[1], ", ".join(TERRAINS)))
        _check_wav(_member(root, row[0], "%s, field clip" % where, "clip"),
                   "%s, field clip" % where)
        clips.append(dict(zip(header, (_number(v) for v in row))))
    return clips


def _number(text):
    """CSV cell -> int or float where it reads as one, else the text."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def load(root):
    """Load and validate the dataset at ``root``; raises :class:`DatasetError` if malformed."""
    root = os.fspath(root)
    manifest = _load_manifest(root)
    return Dataset(root, manifest, _load_frames(root), _load_clips(root))

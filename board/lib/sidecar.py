"""Read and check a model sidecar (the contract in docs/model_contract.md).

    contract = sidecar.read("models/force.json", "force")
    contract["model_path"]      # "models/force.tflite" (relative: the flash is the cwd)
    sidecar.check_tensors(contract, input_shape, output_count, "force.json")   # once loaded

Every problem raises ``SidecarError`` naming the file and the field, e.g.
``force.json: input.resize.width must be an integer in 1..240``; the app turns it into a
model fault for that task. The file's size is checked before it is read, and whatever goes
wrong while reading (MemoryError, bytes that are not UTF-8, JSON nested too deep) becomes a
``SidecarError`` too. Every number must be finite and in its range, every list of the length
the other fields imply, and the labels must fit the hello message (``LABELS_BYTES``).
"""
import binascii
import hashlib
import json
import os

CONTRACT = 1
MIC_RATE = 16000
MAX_BYTES = 16384           # a sidecar is read whole; the shipped ones are about 3 kB
MODEL_MAX_BYTES = 512 * 1024    # a model file bigger than this is refused unread
FRAME = (240, 160)          # the camera frame the force input is shrunk from
MAX_LABELS = 16
LABEL_MAX = 24              # bytes of one label (UTF-8)
LABELS_BYTES = 120          # all labels with their length bytes: what the hello has room for
REFERENCE_MAX_FRAMES = 64   # board/lib/reference.py MAX_FRAMES
STILL_DEFAULT = 1.7         # input.reference.still when absent (DN, gain-matched: docs/tare.md)
STILL_MAX = 255             # an RMS difference of 8-bit pixels is at most 255
KINDS = ("pixels", "tile_flow")     # input.kind of a force model (absent: pixels)
TILE_FLOW_MAX_PIXELS = 120 * 80     # the resized frame of a tile-flow model (its heap: ~10 B/px)
TILE_FLOW_MAX_TILES = 16            # tile rows, tile columns
TILE_MIN, TILE_MAX = 4, 32          # pixels of a tile's side
MAX_ABS = 1e30              # larger numbers are taken for overflow (1e999 parses as inf)
# feature ranges the firmware's audio ring and MFCC buffers can honour (app.RUN_RING: 4,096
# samples, of which the window must stay readable for a block after it completes)
N_FFT = (256, 512, 1024)
MAX_WINDOW = 2048
MAX_MELS = 64


class SidecarError(ValueError):
    pass


def _get(d, path, name):
    value = d
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            raise SidecarError("%s: missing %s" % (name, path))
        value = value[key]
    return value


def _finite(v):
    return (isinstance(v, (int, float)) and not isinstance(v, bool)
            and v - v == 0 and -MAX_ABS < v < MAX_ABS)    # v - v is nan for inf and nan


def _int(d, path, name, lo, hi):
    v = _get(d, path, name)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise SidecarError("%s: %s must be an integer in %d..%d" % (name, path, lo, hi))
    return v


def _number(d, path, name):
    v = _get(d, path, name)
    if not _finite(v):
        raise SidecarError("%s: %s must be a finite number" % (name, path))
    return v


def _numbers(d, path, name, n):
    v = _get(d, path, name)
    if not isinstance(v, list) or len(v) != n:
        raise SidecarError("%s: %s must be a list of %d numbers" % (name, path, n))
    for i in range(n):
        if not _finite(v[i]):
            raise SidecarError("%s: %s[%d] is not finite" % (name, path, i))
    return v


def _expect(d, path, name, allowed):
    v = _get(d, path, name)
    for a in allowed:
        if type(v) is type(a) and v == a:
            return v
    raise SidecarError("%s: %s=%s, needs %s" % (name, path, _show(v), "|".join(
        str(a) for a in allowed)))


def _show(v):
    """A short repr: a sidecar value may be anything, and the fault text has 60 characters."""
    text = repr(v)
    return text if len(text) <= 16 else text[:13] + "..."


def _shape(c, name):
    shape = _get(c, "input.shape", name)
    if not isinstance(shape, list) or not 1 <= len(shape) <= 4:
        raise SidecarError("%s: input.shape must be a list of 1 to 4 integers" % name)
    for d in shape:
        if isinstance(d, bool) or not isinstance(d, int) or not 1 <= d <= 65535:
            raise SidecarError("%s: input.shape must be a list of 1 to 4 integers" % name)
    return shape


def _check_reference(c, name):
    """``input.reference``'s take: ``frames`` (K) and the optional ``still``, the RMS
    difference in DN to the take's first frame up to which a frame is still (added)."""
    _int(c, "input.reference.frames", name, 1, REFERENCE_MAX_FRAMES)
    if "still" in c["input"]["reference"]:
        v = _number(c, "input.reference.still", name)
        if not 0 < v <= STILL_MAX:
            raise SidecarError("%s: input.reference.still must be in (0, %d] DN"
                               % (name, STILL_MAX))


def still(spec):
    """The stillness threshold of a reference ``spec`` (the sidecar's ``input.reference``,
    checked): ``still``, or ``STILL_DEFAULT`` when absent."""
    return spec.get("still", STILL_DEFAULT)


def _check_pixels(c, name, h, w):
    """``input.kind`` absent or "pixels": the resized frame itself, optionally minus the
    unloaded sole (``input.reference``, board/lib/reference.py)."""
    _expect(c, "input.pixel_scale", name, ("x/255",))
    if _shape(c, name) != [1, h, w, 1]:
        raise SidecarError("%s: input.shape must be [1, %d, %d, 1] (input.resize)" % (name, h, w))
    if "reference" in _get(c, "input", name):
        if not isinstance(_get(c, "input.reference", name), dict):
            raise SidecarError("%s: input.reference must be an object" % name)
        _check_reference(c, name)
        _expect(c, "input.reference.offset", name, (128,))


def _check_tile_flow(c, name, h, w):
    """``input.kind`` "tile_flow" (board/lib/tile_flow.py): the tile grid, its margin and
    ridge, a reference (required) and the input of 2 x rows x cols values."""
    if h * w > TILE_FLOW_MAX_PIXELS:
        raise SidecarError("%s: input.resize %dx%d, tile_flow takes <= %d px"
                           % (name, w, h, TILE_FLOW_MAX_PIXELS))
    if not isinstance(_get(c, "input.tile_flow", name), dict):
        raise SidecarError("%s: input.tile_flow must be an object" % name)
    tiles = _get(c, "input.tile_flow.tiles", name)
    if not isinstance(tiles, list) or len(tiles) != 2:
        raise SidecarError("%s: input.tile_flow.tiles must be [rows, cols]" % name)
    for t in tiles:
        if isinstance(t, bool) or not isinstance(t, int) or not 1 <= t <= TILE_FLOW_MAX_TILES:
            raise SidecarError("%s: input.tile_flow.tiles must be 2 integers in 1..%d"
                               % (name, TILE_FLOW_MAX_TILES))
    m = _int(c, "input.tile_flow.margin", name, 1, 16)
    th, tw = (h - 2 * m) // tiles[0], (w - 2 * m) // tiles[1]
    if not (TILE_MIN <= th <= TILE_MAX and TILE_MIN <= tw <= TILE_MAX):
        raise SidecarError("%s: input.tile_flow: tiles of %dx%d px, need %d..%d"
                           % (name, tw, th, TILE_MIN, TILE_MAX))
    ridge = _number(c, "input.tile_flow.ridge", name)
    if not 0 < ridge <= 1:
        raise SidecarError("%s: input.tile_flow.ridge must be in (0, 1]" % name)
    if not isinstance(_get(c, "input.reference", name), dict):
        raise SidecarError("%s: input.reference must be an object" % name)
    _check_reference(c, name)
    n = 2 * tiles[0] * tiles[1]
    if _shape(c, name) != [1, n]:
        raise SidecarError("%s: input.shape must be [1, %d] (input.tile_flow.tiles)" % (name, n))


def _check_force(c, name):
    inp = _get(c, "input", name)
    kind = _expect(c, "input.kind", name, KINDS) if "kind" in inp else "pixels"
    _expect(c, "input.resize.method", name, ("nearest", "area"))
    w = _int(c, "input.resize.width", name, 1, FRAME[0])
    h = _int(c, "input.resize.height", name, 1, FRAME[1])
    if kind == "tile_flow":
        _check_tile_flow(c, name, h, w)
    else:
        _check_pixels(c, name, h, w)
    names = _get(c, "output.names", name)
    if not isinstance(names, list) or len(names) != 3:
        raise SidecarError("%s: output.names must list 3 outputs" % name)
    for n in names:
        if not isinstance(n, str):
            raise SidecarError("%s: output.names must be strings" % name)
    output = _get(c, "output", name)
    if "units" in output:
        _expect(c, "output.units", name, ("N",))
    lo = _numbers(c, "output.scaling.min", name, 3)
    hi = _numbers(c, "output.scaling.max", name, 3)
    for i in range(3):
        if hi[i] <= lo[i]:
            raise SidecarError("%s: output.scaling.max[%d] <= min[%d]" % (name, i, i))


def _check_labels(c, name):
    labels = _get(c, "output.labels", name)
    if not isinstance(labels, list) or not 1 <= len(labels) <= MAX_LABELS:
        raise SidecarError("%s: output.labels must list 1 to %d labels" % (name, MAX_LABELS))
    total = 0
    for label in labels:
        if not isinstance(label, str):
            raise SidecarError("%s: output.labels must be strings" % name)
        n = len(label.encode())
        if not 1 <= n <= LABEL_MAX:
            raise SidecarError("%s: output.labels must have 1 to %d bytes each" % (name,
                                                                                   LABEL_MAX))
        total += 1 + n
    if total > LABELS_BYTES:
        raise SidecarError("%s: labels take %d B, the hello has room for %d"
                           % (name, total, LABELS_BYTES))
    return labels


def _check_terrain(c, name):
    _check_labels(c, name)
    f = "features."
    _expect(c, f + "sample_rate", name, (MIC_RATE,))
    n_fft = _get(c, f + "n_fft", name)
    if n_fft not in N_FFT or isinstance(n_fft, bool) or not isinstance(n_fft, int):
        raise SidecarError("%s: features.n_fft must be one of %s" % (
            name, "|".join(str(n) for n in N_FFT)))
    hop = _int(c, f + "hop", name, 32, n_fft)
    window = _int(c, f + "window", name, n_fft, MAX_WINDOW)
    n_mels = _int(c, f + "n_mels", name, 1, MAX_MELS)
    n_mfcc = _int(c, f + "n_mfcc", name, 1, n_mels)
    _int(c, f + "pre_trigger", name, 0, window - 1)
    fmin = _number(c, f + "fmin", name)
    fmax = _number(c, f + "fmax", name)
    if hop < 1 or not 0 <= fmin < fmax <= MIC_RATE / 2:
        raise SidecarError("%s: features need 0 <= fmin < fmax <= 8000" % name)
    _expect(c, f + "mel", name, ("htk-linear-hz",))
    _expect(c, f + "log", name, ("10log10",))
    _expect(c, f + "dct", name, ("ortho",))
    _numbers(c, f + "standardise.mean", name, n_mfcc)
    std = _numbers(c, f + "standardise.std", name, n_mfcc)
    for s in std:
        if s == 0:
            raise SidecarError("%s: features.standardise.std has a zero" % name)
    if _shape(c, name) != [1, n_mfcc]:
        raise SidecarError("%s: input.shape must be [1, %d] (features.n_mfcc)" % (name, n_mfcc))


def check(contract, task, name):
    """Validate a parsed sidecar for ``task``; raise SidecarError naming ``name`` and the field."""
    if not isinstance(contract, dict):
        raise SidecarError("%s: top level must be an object" % name)
    _expect(contract, "contract", name, (CONTRACT,))
    _expect(contract, "task", name, (task,))
    model = _get(contract, "model", name)
    if not isinstance(model, str) or not model or "/" in model or len(model) > 64:
        raise SidecarError("%s: model must be a file name" % name)
    digest = _get(contract, "sha256", name)
    if not isinstance(digest, str) or len(digest) != 64:
        raise SidecarError("%s: sha256 must be 64 hex digits" % name)
    for ch in digest:
        if ch not in "0123456789abcdef":
            raise SidecarError("%s: sha256 must be 64 lowercase hex digits" % name)
    if not isinstance(_get(contract, "input", name), dict):
        raise SidecarError("%s: input must be an object" % name)
    if not isinstance(_get(contract, "output", name), dict):
        raise SidecarError("%s: output must be an object" % name)
    _expect(contract, "input.dtype", name, ("float32",))
    if not isinstance(_get(contract, "provenance", name), dict):
        raise SidecarError("%s: provenance must be an object" % name)
    if "model_bytes" in contract:
        _int(contract, "model_bytes", name, 1, MODEL_MAX_BYTES)
    if task == "force":
        _check_force(contract, name)
    else:
        _check_terrain(contract, name)


def hwc(shape):
    """(height, width, channels) of a tensor shape as OpenMV's ``tf`` maps it (libtf: [h][w],
    [h][w][c], [1][h][w][c]), for comparing with what ``tf`` reports; None if it has none."""
    n = len(shape)
    if n == 2:
        return (shape[0], shape[1], 1)
    if n == 3:
        return tuple(shape)
    if n == 4 and shape[0] == 1:
        return tuple(shape[1:])
    return None


def outputs(contract):
    """How many values the model must output: 3 forces, or one per terrain label."""
    if contract["task"] == "force":
        return 3
    return len(contract["output"]["labels"])


def check_tensors(contract, input_shape, output_count, name, dtypes_ok=True):
    """Compare the loaded model's tensors with the sidecar: ``input_shape`` as the model reports
    it (a full shape from ``ml``, (h, w, c) from ``tf``), ``output_count`` its output values."""
    want = contract["input"]["shape"]
    got = tuple(input_shape)
    if got != tuple(want) and got != hwc(want):
        raise SidecarError("%s: input.shape %s, model has %s" % (name, want, list(got)))
    if output_count != outputs(contract):
        raise SidecarError("%s: model has %d outputs, sidecar %d" % (
            name, output_count, outputs(contract)))
    if not dtypes_ok:
        raise SidecarError("%s: model tensors are not float32" % name)


def read(path, task):
    """Parse and check the sidecar at ``path``; add ``model_path`` (the model beside it)."""
    name = path[path.rfind("/") + 1:]
    try:
        size = os.stat(path)[6]
    except OSError:
        raise SidecarError("%s: missing" % name)
    try:
        if size > MAX_BYTES:
            raise SidecarError("%s: %d bytes, at most %d" % (name, size, MAX_BYTES))
        with open(path, "rb") as f:
            # read(n) allocates n bytes before it reads (stream_read_generic, py/stream.c):
            # the file's own size, not the 16 kB limit, which a fragmented heap may not have
            raw = f.read(size)
        try:
            text = raw.decode()
        except ValueError:
            raise SidecarError("%s: not UTF-8" % name)
        raw = None
        try:
            contract = json.loads(text)
        except ValueError:
            raise SidecarError("%s: not valid JSON" % name)
        text = None
        check(contract, task, name)
    except SidecarError:
        raise
    except MemoryError:
        raise SidecarError("%s: MemoryError" % name)
    except Exception as e:          # anything else the file can provoke
        raise SidecarError("%s: %s %s" % (name, type(e).__name__, e))
    folder = path[:path.rfind("/") + 1]
    contract["model_path"] = folder + contract["model"]
    return contract


def model_size(contract):
    """Size of the model file, checked before a byte of it is read (``SidecarError``)."""
    path = contract["model_path"]
    name = path[path.rfind("/") + 1:]
    try:
        size = os.stat(path)[6]
    except OSError:
        raise SidecarError("%s: missing" % name)
    if size > MODEL_MAX_BYTES:
        raise SidecarError("%s: %d bytes, at most %d" % (name, size, MODEL_MAX_BYTES))
    want = contract.get("model_bytes")
    if want is not None and size != want:
        raise SidecarError("%s: %d bytes, sidecar says %d" % (name, size, want))
    return size


def file_sha256(path, chunk=512):
    """Lowercase hex SHA-256 of a file, read through one preallocated buffer."""
    h = hashlib.sha256()
    buf = bytearray(chunk)
    mv = memoryview(buf)
    with open(path, "rb") as f:
        while True:
            n = f.readinto(buf)
            if not n:
                break
            h.update(mv[:n])
    return binascii.hexlify(h.digest()).decode()

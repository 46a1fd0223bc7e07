"""Shared state of the MicroPython stand-ins: virtual clock, run limit, audio stimulus, report.

Not an OpenMV module: ``boot.py`` configures it and the stand-ins (``sensor``, ``audio``,
``tf``/``ml``) drive it. Everything it allocates is made once in :func:`configure`, before board
code runs, so ``tools/budget.py`` measures it as stand-in overhead (``stub_bytes``) and
subtracts it; the pixel buffer of the frame buffer (see ``image``) is counted in ``fb_shadow``.

Virtual time: each ``sensor.snapshot()`` is one camera frame, returned at the next point of
the 1e6/43 us frame grid (a whole period after the last one when nothing ran between). Audio
blocks of 512 samples (32 ms), or of 256 (16 ms: the halves of the same patterns) when
``audio.init`` asked for them, fall due on the same clock and are delivered as OpenMV v4.4.2+
does: the sample conversion and the callback run as one scheduled task, and a block that
arrives while the previous task is still pending is dropped (``openmv_api.md`` section 3).
"""
import array
import gc
import json
import micropython
import struct
import sys

FRAME_US = 1000000 // 43
BLOCK_US = 32000
BLOCK_SAMPLES = 512

frames = 0          # stop after this many snapshots (0: never)
impact_blocks = 40  # an impact every so many audio blocks
leak_every = 0      # frames between live-heap samples (gc.collect!), 0: off
models = {}         # "/models/x.tflite" -> facts measured on the host (shapes, arena)
layout = None       # the heap areas boot.py carved (split heap), for the report
usb = None          # host file receiving what board code sends on USB_VCP / UART

frame = 0
t_us = 0
fb_shadow = 0       # bytes of host-only frame-buffer pixels the stand-ins made on the heap
pool = {}           # v5.0: model path -> bytes put in the UMA pool (did not fit the GC heap)
_next_block_us = BLOCK_US


def _imul(a, b):
    return a * b


def _idiv(a, b):
    return a / b


try:    # ``x *= y`` / ``x /= y`` of the staged board code (tools/budget_inplace.py) until the
    import builtins     # ulab stand-in, once imported, puts its in-place ones here
    builtins._paw_imul = _imul
    builtins._paw_idiv = _idiv
    del builtins
except (ImportError, AttributeError):
    pass
_block = 0
_cb = None
_pcm = None
_pending = False
_quiet = None
_burst = None
_halves = None      # memoryview halves of _quiet and _burst, for 256-sample blocks
_block_us = BLOCK_US
_stats = {"blocks": 0, "dropped": 0, "impacts": 0}
_leak = None
_leak_n = 0


def _noise(buf, start, amp, seed):
    """Fill int16 samples of ``buf`` from ``start`` with noise decaying from ``amp`` (ints only,
    so making the patterns leaves no garbage that would fragment the heap)."""
    x = seed
    a = amp << 10
    for i in range(start, len(buf) // 2):
        x = (1103515245 * x + 12345) & 0x7FFFFFFF
        struct.pack_into("<h", buf, 2 * i, (a >> 10) * ((x >> 8) % 2001 - 1000) // 1000)
        a = max(a * 1019 // 1024, 30 << 10)
    return a >> 10


def configure(path):
    """Read the run's control file and make every buffer the stimulus needs."""
    global frames, impact_blocks, leak_every, models, usb, _quiet, _burst, _leak, _halves
    with open(path) as f:
        ctl = json.load(f)
    frames = ctl.get("frames", 0)
    impact_blocks = max(4, ctl.get("impact_blocks", 40))
    leak_every = ctl.get("leak_every", 0)
    models = ctl.get("models", {})
    usb = open(path.rsplit("/", 1)[0] + "/usb.bin", "wb")
    _quiet = bytearray(2 * BLOCK_SAMPLES)
    _burst = (bytearray(2 * BLOCK_SAMPLES), bytearray(2 * BLOCK_SAMPLES),
              bytearray(2 * BLOCK_SAMPLES))
    _noise(_quiet, 0, 30, 7)
    # an impact: decaying broadband burst over three blocks (~96 ms), onset mid-block
    _noise(_burst[0], 0, 30, 7)
    amp = _noise(_burst[0], 200, 14000, 11)
    amp = _noise(_burst[1], 0, amp, 13)
    _noise(_burst[2], 0, amp, 17)
    _halves = [(memoryview(b)[:BLOCK_SAMPLES], memoryview(b)[BLOCK_SAMPLES:])
               for b in (_burst[0], _burst[1], _burst[2], _quiet)]
    if leak_every and frames:
        _leak = array.array("i", bytearray(4 * (frames // leak_every + 1)))
    gc.collect()


def usb_write(data):
    usb.write(data)
    return len(data)


def audio_start(pcm, cb):
    """audio.start_streaming: from now on, due blocks are written to ``pcm`` and ``cb`` runs."""
    global _cb, _pcm, _next_block_us, _block_us
    _cb = cb
    _pcm = pcm
    _block_us = BLOCK_US * len(pcm) // (2 * BLOCK_SAMPLES)
    _next_block_us = t_us + _block_us


def audio_stop():
    global _cb
    _cb = None


def _deliver(_):
    global _pending
    _pending = False
    if _cb is None:
        return
    half = len(_pcm) < 2 * BLOCK_SAMPLES       # 256-sample blocks: halves of the patterns
    n = _block // 2 if half else _block
    phase = n % impact_blocks
    if half:
        _pcm[:] = _halves[phase if phase < 3 else 3][_block & 1]
        if phase == 0 and not _block & 1:
            _stats["impacts"] += 1
    elif phase < 3:
        _pcm[:] = _burst[phase]
        if phase == 0:
            _stats["impacts"] += 1
    else:
        _pcm[:] = _quiet
    _cb(_pcm)


def _blocks_due():
    global _next_block_us, _block, _pending
    while _cb is not None and _next_block_us <= t_us:
        _next_block_us += _block_us
        _block += 1
        _stats["blocks"] += 1
        if _pending:
            _stats["dropped"] += 1
            continue
        _pending = True
        micropython.schedule(_deliver, None)


def advance(us):
    """Idle or busy device time (``time.sleep_ms`` is host time; only the camera moves this)."""
    global t_us
    t_us += us
    _blocks_due()


def snapshot():
    """One camera frame at the next grid point: count it, end the run after ``frames``, deliver
    due audio (blocks completing during the wait are scheduled after it, as on 4.x)."""
    global frame, _leak_n
    frame += 1
    if frames and frame > frames:
        raise SystemExit
    if leak_every and frame % leak_every == 0:
        gc.collect()
        _leak[_leak_n] = gc.mem_alloc()
        _leak_n += 1
    advance(FRAME_US - t_us % FRAME_US)


def model_facts(path):
    """Facts about a model file measured on the host (``tools/budget.py``), by flash path."""
    if not path.startswith("/"):
        path = "/" + path
    try:
        return models[path]
    except KeyError:
        raise OSError("stand-in has no facts for model %s (budget stages only /models)" % path)


def pool_alloc(path, nbytes):
    """A model's weights went to the UMA pool (v5.0), off the GC heap: note it for the report."""
    pool[path] = nbytes


def finish(error):
    """Print the run report as one ``PAW-REPORT {json}`` line on stdout."""
    done = frame - 1 if frames and frame > frames else frame
    gc.collect()
    report = {
        "frames": done,
        "blocks": _stats["blocks"],
        "dropped": _stats["dropped"],
        "impacts": _stats["impacts"],
        "live_end": gc.mem_alloc(),
        "fb_shadow": fb_shadow,
        "pool": pool,
        "layout": layout,
        "leak": list(_leak[:_leak_n]) if _leak else [],
        "leak_every": leak_every,
        "stubs": sorted(name for name, m in sys.modules.items()
                        if getattr(m, "__file__", "").startswith("/.stubs/")),
        "error": None if error is None else "%s: %s" % (type(error).__name__, error),
    }
    usb.close()
    sys.stdout.write("PAW-REPORT " + json.dumps(report) + "\n")

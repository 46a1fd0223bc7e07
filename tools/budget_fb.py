"""The frame buffer / pool check of the budget (``tools/budget.py``, check 3): the models
as the release places them, the camera's frame buffers and the largest scratch request of
a frame, simulated in each profile's ``FrameBufferModel``."""
import re
from pathlib import Path

from host_emulator.runtime import FrameBufferModel
from tools.budget_table import kb, limits

FRAME = (240, 160)              # HQVGA grayscale, one byte per pixel


def _order(facts):
    """Models in the order board/lib/app.py loads them: force, then terrain."""
    return sorted(facts.items(), key=lambda kv: ("terrain" in kv[0], kv[0]))


def check_fb(budget, profile, facts, loads_to_fb, pooled=(), buffers=-1):
    """Frame buffers and scratch memory of one profile, simulated in its FrameBufferModel:
    the models as the release places them (load_to_fb; v5.0: only those the heap run pushed
    into the pool), the camera's automatic frame-buffer count at HQVGA grayscale, then the
    largest scratch request of a frame (the in-place resize copies the 240x160 frame; on 4.4
    each inference makes its TFLM arena, arena + 1024, on fb_alloc)."""
    lim = limits(profile)
    prof = lim["profile"]
    fb = FrameBufferModel.for_profile(prof)
    kind = "pool" if lim["pool"] else "fb_alloc"
    models = 0
    problems = []
    for path, f in _order(facts):
        here = (prof.has_tf and loads_to_fb) or (prof.has_ml and prof.ml_load_to_fb
                                                 and loads_to_fb) or path in pooled
        if not here:
            continue
        if not fb.fits(f["len"]):
            problems.append("%s does not fit (%d B)" % (path, f["len"]))
            continue
        fb.alloc(f["len"], path, permanent=True)
        models += f["len"]
        if prof.has_tf and not fb.fits(f["arena"] + 1024):     # tf.load's trial arena
            problems.append("tf.load %s: no room for its arena" % path)
    w, h = FRAME
    try:
        fb.set_buffers(-1, w * h * 2)               # set_framesize: the automatic count
        count = fb.set_buffers(buffers, w * h * 2) if buffers != -1 else fb.n_buffers
    except ValueError as e:
        count = 0
        problems.append(str(e))
    fb.set_frame(w * h)
    scratch = [("in-place resize copy", w * h)]
    if prof.has_tf:
        scratch += [("TFLM arena of %s" % m, f["arena"] + 1024) for m, f in _order(facts)]
    what, peak = max(scratch, key=lambda s: s[1]) if scratch else ("", 0)
    for label, n in scratch:
        if not fb.fits(n):
            problems.append("%s (%d B) does not fit" % (label, n))
    frames = fb.frames()
    budget.add("frame buffer", "%d x 240x160 buffers, profile %s" % (count, profile),
               kb(frames), kb(lim["region"] if lim["pool"] else prof.fb_bytes),
               count > 0, "%d B each (w*h*2 + 32), count %s; %s"
               % (fb.buffer_bytes + fb.vbuffer if count > 1 else frames,
                  "set_framebuffers(%d) in board code" % buffers if buffers != -1
                  else "the release's automatic one",
                  "one %s UMA pool (OMV_UMA_BLOCK0_SIZE)" % kb(prof.memory_pool_bytes)
                  if lim["pool"] else "OMV_FB_SIZE"), profile)
    used = models + peak
    cap = fb.capacity()
    budget.add("frame buffer", "%s, profile %s" % (kind, profile), kb(used), kb(cap),
               not problems and used <= cap,
               "models %d B + largest scratch %d B (%s)%s" % (
                   models, peak, what, ("; " + "; ".join(problems)) if problems else
                   "; %s left" % kb(cap - used)), profile)
    return fb


def framebuffers_requested(board):
    """The count board code passes to ``sensor.set_framebuffers(N)``, or -1 (the release's
    automatic count)."""
    for p in sorted((Path(board) / "lib").glob("*.py")) + [Path(board) / "main.py"]:
        found = re.search(r"set_framebuffers\((\d+)\)", p.read_text()) if p.is_file() else None
        if found:
            return int(found.group(1))
    return -1


def loads_models_to_fb(board):
    """Whether board code asks for load_to_fb=True (backend.py)."""
    return any("load_to_fb=True" in p.read_text() for p in (Path(board) / "lib").glob("*.py"))


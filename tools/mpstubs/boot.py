"""Start board code on the MicroPython unix port as OpenMV would (run by tools/budget.py).

Usage (cwd = the staged flash directory)::

    micropython -X heapsize=183K tools/mpstubs/boot.py STUBS_PROFILE STUBS_COMMON CONTROL

The flash directory becomes the VFS root, as on OpenMV (``/main.py``, ``/lib``, ``/models``);
the stand-in folders are mounted under ``/.stubs`` and searched before ``/lib``, as built-in C
modules are on the board. ``CONTROL`` is a folder whose ``control.json`` configures ``_paw``
(frame limit, impacts, model facts). ``main.py`` then runs as ``__main__``; the stand-in camera
ends the run with SystemExit.

Split heap: with ``"layout": {"areas": [n0, n1, ...]}`` in ``control.json`` the free heap is
carved, before anything else runs, into areas of those sizes with a held 4 KiB fence after each
and the rest held too, so no allocation can span two areas, as on the board's split GC heap
(``gc_add``); ``{"chop": n}`` carves the whole free heap into areas of n bytes (the budget's
"largest block needed" search). A carve that does not come out in address order fails the run.
"""
import gc
import json
import os
import sys
import uctypes

FENCE = 4096


def carve(layout):
    """Carve the free heap as ``layout`` says; return what must stay held (fences, rest)."""
    gc.collect()
    sizes = list(layout.get("areas", ()))
    if layout.get("chop"):
        n = layout["chop"]
        sizes = [n] * max(1, (gc.mem_free() - 2 * FENCE) // (n + FENCE + 64))
    holds, keep, prev = [], [], 0
    for size in sizes:
        hold = bytearray(size)
        fence = bytearray(FENCE)
        a, f = uctypes.addressof(hold), uctypes.addressof(fence)
        if not prev < a < a + size <= f <= a + size + 128:
            raise RuntimeError("boot: heap carve out of order (area %d at %x, fence at %x)"
                               % (size, a, f))
        prev = f
        holds.append(hold)
        keep.append(fence)
    step = 1024
    free = gc.mem_free()
    while free > step:                 # hold the rest: only the carved areas stay free
        try:
            keep.append(bytearray(free))
        except MemoryError:
            free -= step
            continue
        free = gc.mem_free() - step
    del holds
    gc.collect()
    return keep

flash = os.getcwd()
os.umount("/")
os.mount(os.VfsPosix(flash), "/")
os.mount(os.VfsPosix(sys.argv[1]), "/.stubs/p")
os.mount(os.VfsPosix(sys.argv[2]), "/.stubs/c")
os.mount(os.VfsPosix(sys.argv[3]), "/.stubs/ctl")
os.chdir("/")
sys.path[:] = ["", "/.stubs/p", "/.stubs/c", "/lib"]

with open("/.stubs/ctl/control.json") as _f:
    _layout = json.load(_f).get("layout")
_held = carve(_layout) if _layout else None
del _f

import _paw  # noqa: E402  (after the mounts)

_paw.configure("/.stubs/ctl/control.json")
_paw.layout = _layout
del flash
# running main.py: tools/armsim/heap.py runs it with these lines too, up to "except SystemExit"
try:
    with open("/main.py") as f:
        _src = f.read()
    _code = compile(_src, "main.py", "exec")
    del _src
    exec(_code, {"__name__": "__main__"})
except SystemExit:
    _paw.finish(None)
except Exception as e:  # MemoryError above all: report it with its traceback
    sys.print_exception(e, sys.stderr)
    _paw.finish(e)
    sys.exit(1)

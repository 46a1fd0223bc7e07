"""Start board code on the MicroPython unix port as OpenMV would (run by tools/budget.py).

Usage (cwd = the staged flash directory)::

    micropython -X heapsize=183K tools/mpstubs/boot.py STUBS_PROFILE STUBS_COMMON CONTROL

The flash directory becomes the VFS root, as on OpenMV (``/main.py``, ``/lib``, ``/models``);
the stand-in folders are mounted under ``/.stubs`` and searched before ``/lib``, as built-in C
modules are on the board. ``CONTROL`` is a folder whose ``control.json`` configures ``_paw`` (frame limit, impacts, model
facts). ``main.py`` then runs as ``__main__``; the stand-in camera ends the run with SystemExit.
"""
import os
import sys

flash = os.getcwd()
os.umount("/")
os.mount(os.VfsPosix(flash), "/")
os.mount(os.VfsPosix(sys.argv[1]), "/.stubs/p")
os.mount(os.VfsPosix(sys.argv[2]), "/.stubs/c")
os.mount(os.VfsPosix(sys.argv[3]), "/.stubs/ctl")
os.chdir("/")
sys.path[:] = ["", "/.stubs/p", "/.stubs/c", "/lib"]

import _paw  # noqa: E402  (after the mounts)

_paw.configure("/.stubs/ctl/control.json")
del flash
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

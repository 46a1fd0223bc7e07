"""The import bridge: board modules run from a flash folder in their own namespace.

A :class:`Board` is one booted board's module world. Each board module is executed with its own
``__builtins__`` dict whose ``__import__``, ``open`` and ``print`` are the board's, so that inside
board code

- OpenMV/MicroPython names (``sensor``, ``image``, ``audio``, ``tf``, ``ml``, ``pyb``, ``omv``,
  ``time``/``utime``, ``micropython``, ``gc``, ``ulab``) resolve to ``host_emulator.openmv.*``;
  ``os``/``uos`` is the flash filesystem, ``sys`` a thin MicroPython-like sys;
- ``u``-aliases map to the CPython modules MicroPython also has (``ustruct`` -> ``struct``...);
- board modules come from the board's ``sys.path`` (the profile's ``sys_path``: ``['',
  '.frozen']`` on 4.4, where nothing adds a lib folder (``mp_init``; ``src/omv/ports/stm32/
  main.c@v4.4.2``), ``['', '.frozen', '/flash', '/flash/lib']`` on 4.6 and 5.0
  (``scripts/libraries/_boot.py@v4.6.20``/``@v5.0.0``)); each entry is looked up as
  ``mp_vfs_import_stat`` does (``''`` is the cwd, a folder before ``name.py``);
- anything else raises ``ImportError: no module named 'numpy'`` as MicroPython does.

Host code never sees any of this in ``sys.modules``: numpy and tflite-micro keep CPython's own
``time``, ``gc`` and ``os``. ``open()`` in board code takes board paths (``uos.FlashFS``: the flash
is at the profile's ``flash_mount``, ``/`` on 4.4 and ``/flash`` under a virtual root on 4.6 and
5.0; the cwd is the flash root at boot) and
``print()`` writes to the host's stdout and, as on the board where stdout is the USB CDC
(``\\n`` sent as ``\\r\\n``), to the serial stream.

What board code gets of MicroPython's builtins, stdlib and ``sys`` is
:mod:`host_emulator.mp_subset`; cost accounting (:func:`host_emulator.tracer.accounting`, a
``sys.settrace`` line tracer restricted to code :meth:`Board.owns`) charges each executed line
of it what its bytecode costs and is the point "between statements" where the device
delivers scheduled callbacks.
"""

import builtins
import importlib
import io
import os
import traceback
import types
import weakref

from host_emulator import runtime
from host_emulator.mp_subset import BUILTIN_OVERRIDES, MP_BUILTINS, make_sys, mp_module
from host_emulator.openmv import _surface, uos
from host_emulator.tracer import accounting

_EMULATED = {
    "sensor": "sensor", "image": "image", "audio": "audio", "tf": "tf", "ml": "ml",
    "pyb": "pyb", "omv": "omv", "time": "utime", "utime": "utime",
    "micropython": "micropython", "gc": "gc", "ulab": "ulab",
    "machine": "machine", "csi": "csi",
}
_STDLIB = {
    "struct": "struct", "ustruct": "struct", "json": "json", "ujson": "json",
    "array": "array", "uarray": "array", "math": "math", "cmath": "cmath",
    "hashlib": "hashlib", "uhashlib": "hashlib", "binascii": "binascii",
    "ubinascii": "binascii", "collections": "collections", "ucollections": "collections",
    "io": "io", "uio": "io", "re": "re", "ure": "re", "errno": "errno", "uerrno": "errno",
    "select": "select", "uselect": "select", "heapq": "heapq", "uheapq": "heapq",
    "random": "random", "urandom": "random",
}
_FILESYSTEM = ("os", "uos")


def _no_module(name):
    return ImportError("no module named '%s'" % name)


class Board:
    """One board's module world: flash filesystem, board ``sys``, loaded modules."""

    def __init__(self, flash, device=None):
        self._device = None if device is None else weakref.ref(device)
        dev = device or runtime.device()
        self.fs = uos.FlashFS(flash, dev.profile.flash_mount)
        self.root = self.fs.root
        self.modules = {}
        self._scripts = set()   # scripts run from outside the flash folder count as board code
        self.sys = make_sys(self, dev.profile)
        self.builtins = {name: value for name, value in vars(builtins).items()
                         if name in MP_BUILTINS or name.startswith("__")}
        self.builtins.update(BUILTIN_OVERRIDES)
        self.builtins.update(__import__=self._import, open=self.fs.open, print=self._print,
                             const=lambda value: value)

    @property
    def device(self):
        """The device this board runs on (None: whichever is current when it runs)."""
        return None if self._device is None else self._device()

    # output -----------------------------------------------------------------
    def _dev(self):
        return self.device or runtime.device()

    def serial_text(self, text):
        dev = self._dev()
        data = text.replace("\n", "\r\n").encode()
        dev.serial.stdout(data)
        dev.charge(len(data) * dev.cost.usb_byte_us)

    def _print(self, *args, sep=" ", end="\n", file=None):
        """MicroPython's print: ``sep``, ``end``, ``file`` only (``flush=`` is a TypeError)."""
        if file is not None and file is not self.sys.stdout:
            return builtins.print(*args, sep=sep, end=end, file=file)
        buf = io.StringIO()
        builtins.print(*args, sep=sep, end=end, file=buf)
        self.sys.stdout.write(buf.getvalue())

    # imports ----------------------------------------------------------------
    def _import(self, name, globals=None, locals=None, fromlist=(), level=0):
        if level:
            raise ImportError("can't perform relative import")
        parts = name.split(".")
        top = self.module(parts[0])
        leaf = top
        for i, part in enumerate(parts[1:], 1):
            leaf = self._child(leaf, part, ".".join(parts[:i + 1]))
        if fromlist:
            for item in fromlist:
                if item != "*" and not hasattr(leaf, item):
                    try:
                        self._child(leaf, item, name + "." + item)
                    except ImportError:
                        pass    # the from-import then raises "cannot import name"
            return leaf
        return top

    def _child(self, package, part, dotted):
        if hasattr(package, part):
            return getattr(package, part)
        pkg_name = getattr(package, "__name__", "")
        if pkg_name.startswith("host_emulator.openmv."):
            try:
                child = importlib.import_module(pkg_name + "." + part)
            except ModuleNotFoundError:
                raise _no_module(dotted) from None
            return child
        folder = getattr(package, "__path__", None)
        if folder:
            return self._exec_file(dotted, os.path.join(folder[0], part + ".py"), package)
        raise _no_module(dotted)

    def module(self, name):
        """The module board code gets for ``import name``."""
        if name in self.modules:
            return self.modules[name]
        if name in _EMULATED:
            target = "host_emulator.openmv." + _EMULATED[name]
            try:
                mod = importlib.import_module(target)
            except ModuleNotFoundError as exc:
                if exc.name == target:
                    raise _no_module(name) from None
                raise
            check = getattr(mod, "_board_import_check", None)
            if check is not None:
                check()
            # only the release's names; the ones not emulated say so (openmv/_surface.py)
            mod = _surface.guard_module(name, mod, self._dev().profile, self.modules.values())
        elif name in _FILESYSTEM:
            mod = self.fs
        elif name == "sys":
            mod = self.sys
        elif name in _STDLIB:
            target = _STDLIB[name]          # ustruct is struct, as on the board
            mod = self.modules.get(target) or mp_module(target)
            self.modules[target] = mod
        else:
            _surface.module_check(name, self._dev().profile)
            return self._load_board(name)
        self.modules[name] = mod
        return mod

    def _load_board(self, name):
        """``stat_top_level_dir_or_file`` (``py/builtinimport.c``): each ``sys.path`` entry in
        order (``''``: relative to the cwd; ``.frozen``: the firmware's frozen modules, which
        the emulated modules stand in for), a folder ``entry/name`` before ``entry/name.py``."""
        for entry in self.sys.path:
            if not isinstance(entry, str) or entry == ".frozen":
                continue
            base = name if entry == "" else entry + "/" + name
            folder = self.fs.find(base)
            if folder is not None and os.path.isdir(folder):
                init = os.path.join(folder, "__init__.py")
                if os.path.isfile(init):
                    return self._exec_file(name, init, package_dir=folder)
                return self._namespace(name, folder)
            path = self.fs.find(base + ".py")
            if path is not None and os.path.isfile(path):
                return self._exec_file(name, path)
        raise _no_module(name)

    def _namespace(self, name, folder):
        """A folder without ``__init__.py`` imports as an empty package (MicroPython)."""
        mod = types.ModuleType(name)
        mod.__path__ = [folder]
        self.modules[name] = mod
        return mod

    def _exec_file(self, name, path, parent=None, package_dir=None):
        if not os.path.isfile(path):
            raise _no_module(name)
        mod = types.ModuleType(name)
        mod.__file__ = self.board_path(path)
        if package_dir:
            mod.__path__ = [package_dir]
        mod.__dict__["__builtins__"] = self.builtins
        self.modules[name] = mod
        try:
            self.exec_into(path, mod.__dict__)
        except BaseException:
            self.modules.pop(name, None)
            raise
        if parent is not None:
            setattr(parent, name.rsplit(".", 1)[-1], mod)
        return mod

    def exec_into(self, path, namespace):
        with open(path, "rb") as fh:
            source = fh.read()
        code = compile(source, os.path.realpath(path), "exec", dont_inherit=True)
        exec(code, namespace)

    def board_path(self, host_path):
        host_path = os.path.realpath(host_path)
        if host_path in self._scripts and not self.owns_file(host_path):
            return os.path.basename(host_path)
        return os.path.relpath(host_path, self.root).replace(os.sep, "/")

    # scripts and errors -----------------------------------------------------
    def run(self, path, account=True):
        """Run ``path`` as the board's ``__main__`` on this board's device, with cost
        accounting unless ``account`` is False; returns its namespace. The script's
        exceptions propagate (``format_exception`` renders them the board's way)."""
        dev = self._dev()
        dev.fs = self.fs
        dev.console = self.sys.stdout
        dev.format_exception = self.format_exception
        self._scripts.add(os.path.realpath(path))
        main = types.ModuleType("__main__")
        main.__file__ = self.board_path(path)
        main.__dict__["__builtins__"] = self.builtins
        self.modules["__main__"] = main
        if not account:
            self.exec_into(path, main.__dict__)
            return main.__dict__
        with accounting(dev, self):
            self.exec_into(path, main.__dict__)
        return main.__dict__

    def format_exception(self, exc):
        """MicroPython-style traceback text: board frames only, board paths."""
        lines = ["Traceback (most recent call last):\n"]
        for frame in traceback.extract_tb(exc.__traceback__):
            if self.owns(frame.filename):
                lines.append('  File "%s", line %d, in %s\n'
                             % (self.board_path(frame.filename), frame.lineno, frame.name))
        if isinstance(exc, SyntaxError) and exc.filename and self.owns(exc.filename):
            lines.append('  File "%s", line %s\n' % (self.board_path(exc.filename), exc.lineno))
            exc = SyntaxError(exc.msg)
        kind = next(k for k in type(exc).__mro__ if k.__name__ in MP_BUILTINS).__name__
        text = str(exc)
        lines.append("%s: %s\n" % (kind, text) if text else "%s: \n" % kind)
        return "".join(lines)

    def owns(self, filename):
        """Whether ``filename`` is board code: under the flash folder, or a script run here."""
        if filename.startswith("<"):
            return False                # "<frozen ...>", "<string>": never board code
        try:
            filename = os.path.realpath(filename)
        except OSError:                 # a relative name and no cwd (a test removed it)
            return False
        return self.owns_file(filename) or filename in self._scripts

    def owns_file(self, filename):
        return filename.startswith(self.root + os.sep)


_shared_boards = {}                         # flash root -> Board on the current device
_device_boards = weakref.WeakKeyDictionary()  # device -> {flash root: Board}


def board(flash, device=None):
    """The cached :class:`Board` for a flash folder (and device; dropped with the device)."""
    root = os.path.realpath(flash)
    boards = _shared_boards if device is None else _device_boards.setdefault(device, {})
    found = boards.get(root)
    if found is None:
        found = boards[root] = Board(flash, device)
        found.sys.path.append(MAIN_SYS_PATH)
    return found


#: what ``board/main.py`` appends to ``sys.path`` before it imports the firmware: the flash's
#: lib folder, relative (the cwd is the flash root on every release; 4.4 has no lib entry)
MAIN_SYS_PATH = "lib"


def load(name, flash, device=None):
    """Board module ``name`` as the firmware imports it once ``board/main.py`` has run (the
    profile's ``sys.path`` plus ``MAIN_SYS_PATH``), from ``flash``, cached.

    Host tools use it to share board code: ``boardlib.load('mfcc', flash='board')``. With a
    ``device`` it becomes the current device and its flash; otherwise shims use the current one.
    """
    if device is not None:
        runtime.set_device(device)
    b = board(flash, device)
    if device is not None and device.fs is None:
        device.fs = b.fs
    return b.module(name)


def run_script(path, flash=None, device=None, account=True):
    """Run a board script as ``__main__`` in a fresh Board (flash: the script's folder by
    default) on ``device`` (default: the current one); returns the Board."""
    flash = flash or os.path.dirname(os.path.abspath(path))
    board_ = Board(flash, device or runtime.device())
    board_.run(path, account=account)
    return board_

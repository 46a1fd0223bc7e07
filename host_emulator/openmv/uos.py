"""`os` / `uos` for board code: MicroPython's os on the board's flash, rooted at a host folder.

Board paths: ``/x`` and ``/flash/x`` are ``<flash>/x``; relative paths follow ``chdir``. Paths
cannot leave the flash folder. Errors are OSError with MicroPython's errno names as text
(``OSError: [Errno 2] ENOENT``), as ``extmod/vfs*.c`` raise them. ``stat`` returns MicroPython's
10-tuple (mode, ino, dev, nlink, uid, gid, size, atime, mtime, ctime); ``ilistdir`` yields
(name, type, inode[, size]) with type 0x4000 for folders and 0x8000 for files.
"""

import errno
import os as _os

_S_IFDIR = 0x4000
_S_IFREG = 0x8000


def _oserror(code):
    return OSError(code, errno.errorcode.get(code, str(code)))


class FlashFS:
    """One board's flash filesystem; board code imports an instance of this as ``os``."""

    sep = "/"

    def __init__(self, root):
        self.root = _os.path.realpath(root)
        self._cwd = "/"

    # paths ----------------------------------------------------------------
    def _board_abs(self, path):
        path = str(path)
        if path == "/flash" or path.startswith("/flash/"):
            path = path[len("/flash"):] or "/"
        if not path.startswith("/"):
            path = self._cwd.rstrip("/") + "/" + path
        parts = []
        for part in path.split("/"):
            if part in ("", "."):
                continue
            if part == "..":
                if parts:
                    parts.pop()
                continue
            parts.append(part)
        return "/" + "/".join(parts)

    def host_path(self, path):
        """Host path of a board path."""
        board = self._board_abs(path)
        return _os.path.join(self.root, *board.strip("/").split("/")) if board != "/" else self.root

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except OSError as exc:
            raise _oserror(exc.errno or errno.EIO) from None

    # the os API -------------------------------------------------------------
    def getcwd(self):
        return self._cwd

    def chdir(self, path):
        board = self._board_abs(path)
        if not _os.path.isdir(self.host_path(board)):
            raise _oserror(errno.ENOENT)
        self._cwd = board

    def listdir(self, path=""):
        return sorted(self._call(_os.listdir, self.host_path(path or self._cwd)))

    def ilistdir(self, path=""):
        base = self.host_path(path or self._cwd)
        for name in self.listdir(path):
            full = _os.path.join(base, name)
            if _os.path.isdir(full):
                yield (name, _S_IFDIR, 0, 0)
            else:
                yield (name, _S_IFREG, 0, _os.path.getsize(full))

    def stat(self, path):
        st = self._call(_os.stat, self.host_path(path))
        mode = _S_IFDIR if _os.path.isdir(self.host_path(path)) else _S_IFREG
        size = 0 if mode == _S_IFDIR else st.st_size
        mtime = int(st.st_mtime)
        return (mode, 0, 0, 0, 0, 0, size, mtime, mtime, mtime)

    def statvfs(self, path="/"):
        st = _os.statvfs(self.host_path(path))
        return (st.f_bsize, st.f_frsize, st.f_blocks, st.f_bfree, st.f_bavail, 0, 0, 0, 0,
                255)

    def remove(self, path):
        host = self.host_path(path)
        if _os.path.isdir(host):
            raise _oserror(errno.EISDIR)
        self._call(_os.remove, host)

    def rename(self, old, new):
        self._call(_os.rename, self.host_path(old), self.host_path(new))

    def mkdir(self, path):
        self._call(_os.mkdir, self.host_path(path))

    def rmdir(self, path):
        self._call(_os.rmdir, self.host_path(path))

    def sync(self):
        return None

    def urandom(self, n):
        return _os.urandom(n)

    def uname(self):
        from host_emulator import runtime
        prof = runtime.device().profile
        return _Uname(("pyboard", "pyboard", prof.version_string,
                       "OpenMV %s" % prof.version_string, "NICLAV with STM32H747"))

    def open(self, path, mode="r", *args, **kwargs):
        """``open()`` for board code: the path is a board path."""
        host = self.host_path(path)
        try:
            return open(host, mode, *args, **kwargs)
        except OSError as exc:
            raise _oserror(exc.errno or errno.EIO) from None


class _Uname(tuple):
    sysname = property(lambda self: self[0])
    nodename = property(lambda self: self[1])
    release = property(lambda self: self[2])
    version = property(lambda self: self[3])
    machine = property(lambda self: self[4])

"""The mpremote side of a deploy: the real ``mpremote`` CLI on a port, and the code it runs on
the device (probe, hashes, folder removal and creation).

    dev = Device("/dev/ttyACM0")
    info = dev.eval_json(PROBE)             # release, cwd, blocks free, owned files + SHA-256
    dev.run(["fs", "cp", "x.py", ":.deploy/new/lib/x.py"], what="copying the new files")

Every device path is relative: the flash root is the device's cwd on every supported release
(``tools/deploy.py``). Each failure is one :class:`DeployError` line naming the port or step.
"""
import json
import os
import re
import subprocess
import sys

from tools.flash import FlashError

#: Deploy problems and the stager's are one class: ``tools.budget`` and deploy's CLI catch it.
DeployError = FlashError

BUSY = re.compile(r"in use by another program|could not exclusively lock|Device or resource "
                  r"busy|Resource temporarily unavailable")
NO_REPL = re.compile(r"failed to access|No such file|could not enter raw repl", re.I)


def port_exists(port):
    """Whether ``port`` names a serial port that is there (a path, a port pyserial lists, or a
    name mpremote resolves itself: ``a0``, ``id:...``, ``socket://...``)."""
    if re.match(r"^([acu]\d+|auto|id:.*|port:.*|\w+://.*)$", port):
        return True
    if os.path.exists(port):
        return True
    try:
        from serial.tools import list_ports
        return any(p.device == port for p in list_ports.comports())
    except Exception:           # any exception: no way to list, so let mpremote try
        return True


def short_error(text):
    """The one line of mpremote's output that says what went wrong (an OSError line, say)."""
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    for line in reversed(lines):
        if re.search(r"Error|errno|ENOSPC|EIO|ENOENT|failed", line):
            return line
    return lines[-1] if lines else "no output"


class Device:
    """mpremote (the real CLI, as a subprocess) on one serial port."""

    def __init__(self, port, resume=False, timeout=60):
        self.port = port
        self.resume = resume
        self.timeout = timeout

    def run(self, *commands, what=None):
        """Run mpremote commands (lists of words, chained with ``+``); return stdout.
        ``what``: names the step in the one-line error."""
        argv = [sys.executable, "-m", "mpremote", "connect", self.port]
        if self.resume:
            argv.append("resume")
        for i, cmd in enumerate(commands):
            argv += (["+"] if i else []) + list(cmd)
        try:
            out = subprocess.run(argv, capture_output=True, text=True, timeout=self.timeout)
        except subprocess.TimeoutExpired:
            raise DeployError("%s: no answer from the device within %d s (is another program "
                              "such as OpenMV IDE using it?)" % (self.port, self.timeout))
        text = out.stdout + out.stderr
        if out.returncode:
            if BUSY.search(text):
                if not port_exists(self.port):
                    raise DeployError("%s does not exist: is the Nicla Vision plugged in? "
                                      "(python -m mpremote devs lists the ports)" % self.port)
                raise DeployError("%s is busy: close OpenMV IDE, serial monitors or other "
                                  "mpremote sessions and retry" % self.port)
            if NO_REPL.search(text) and what is None:
                raise DeployError("%s: cannot talk to a MicroPython REPL there (%s)"
                                  % (self.port, short_error(text)))
            raise DeployError("%s: %s" % (what or "mpremote " + " ".join(argv[4:])[:60],
                                          short_error(text)))
        return out.stdout

    def eval_json(self, code, what=None):
        """exec ``code`` on the device; its last printed line is JSON."""
        out = self.run(["exec", code], what=what).strip().splitlines()
        try:
            return json.loads(out[-1])
        except (IndexError, ValueError):
            raise DeployError("unexpected answer from the device: %r" % "\n".join(out)[-200:])


#: what deploy owns on the flash: a file here that the new image does not carry is from an
#: earlier deploy and is removed (reported)
OWNED = ("main.py", "config.json", "lib", "models")
STAGE = ".deploy/new"
COMMIT = ".deploy/commit"

# Device code: the SHA-256 of a file, read in 512-byte pieces (the board's heap is small).
SHA = """def sha(p):
    h = hashlib.sha256()
    with open(p, "rb") as f:
        while True:
            b = f.read(512)
            if not b:
                break
            h.update(b)
    return binascii.hexlify(h.digest()).decode()
"""

# Device code: ``file(path, stat)`` for every file under ``p`` (``p`` itself if a file), and
# ``folder(path)`` for every folder after its contents; nothing for a path that is not there.
WALK = """def walk(p, file, folder=None):
    try:
        st = os.stat(p)
    except OSError:
        return
    if st[0] & 0x4000:
        for e in list(os.ilistdir(p)):
            walk(p + "/" + e[0], file, folder)
        if folder:
            folder(p)
    else:
        file(p, st)
"""

# Device code: the OpenMV release, the file system's block size and free blocks, and every file
# deploy owns with its size and SHA-256; whether a committed deploy is unfinished.
PROBE = ("""
import sys, os, json, hashlib, binascii
r = {"impl": sys.implementation.name, "omv": None, "cwd": os.getcwd(),
     "mpy": getattr(sys.implementation, "_mpy", None)}
try:
    import omv
    r["omv"] = [omv.version_major, omv.version_minor, omv.version_patch]
    r["board"] = omv.board_type()
except ImportError:
    pass
try:
    s = os.statvfs(".")
    r["bsize"] = s[0]
    r["bfree"] = s[4]
    r["free"] = s[0] * s[4]
except (AttributeError, OSError):
    r["free"] = None
""" + SHA + WALK + """files = {}
def found(p, st):
    try:
        files[p] = [st[6], sha(p)]
    except OSError:
        files[p] = [st[6], None]
for p in %r:
    walk(p, found)
r["files"] = files
def exists(p):
    try:
        os.stat(p)
        return True
    except OSError:
        return False
r["pending"] = exists(%r)
r["staging"] = exists(".deploy")
print(json.dumps(r))
""") % (OWNED, COMMIT)

HASH = """
import hashlib, binascii, json
""" + SHA + """r = {}
for p in %r:
    try:
        r[p] = sha(p)
    except OSError:
        r[p] = None
print(json.dumps(r))
"""

RMTREE = """
import os
""" + WALK + """walk(%r, lambda p, st: os.remove(p), os.rmdir)
"""

MKDIRS = """
import os
for d in %r:
    try:
        os.mkdir(d)
    except OSError:
        pass
"""

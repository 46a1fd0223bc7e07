"""End-to-end deploy against a virtual device: the MicroPython unix port behind a pty (socat),
driven by the real mpremote with ``resume`` (the unix port exits on soft reset).

The virtual device has each profile's file system layout, set up with the same ``extmod/vfs.c``
the board runs: on 4.4 the flash folder is mounted at ``/`` and is the cwd
(``src/omv/ports/stm32/main.c@v4.4.2``); on 4.6 and 5.0 it is mounted at ``/flash`` under the
virtual root and is the cwd (``scripts/libraries/_boot.py@v4.6.20``, ``@v5.0.0``), so an
absolute ``:/lib/x.py`` or ``statvfs("/")`` fails there as it does on the board."""
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from host_emulator.profiles import NAMES as PROFILES
from tools import deploy

REPO = Path(__file__).resolve().parents[1]
MICROPYTHON = Path(sys.executable).parent / "micropython"
STUBS = REPO / "tools" / "mpstubs"

pytestmark = pytest.mark.skipif(shutil.which("socat") is None,
                                reason="socat is not installed (apt-get install socat)")

# The device's folder becomes its flash, mounted where the profile mounts it ("/" or "/flash")
# and made the cwd; sys.path is the profile's. The OpenMV stand-ins (for the omv check) are
# mounted at /.stubs when given and searched first, as built-in C modules are.
DEVICE = """
import os, sys
root = os.getcwd()
mount = %r
os.umount("/")
os.mount(os.VfsPosix(root), mount)
stubs = %r
for i, d in enumerate(stubs):
    os.mount(os.VfsPosix(d), "/.stubs/%%d" %% i)
os.chdir(mount)
sys.path[:] = ["/.stubs/%%d" %% i for i in range(len(stubs))] + %r
del root, mount, stubs, i, d
"""
MOUNTS = {"4.4": "/", "4.6": "/flash", "5.0": "/flash"}
SYS_PATHS = {"4.4": ["", ".frozen"], "4.6": ["", ".frozen", "/flash", "/flash/lib"],
             "5.0": ["", ".frozen", "/flash", "/flash/lib"]}


def profile_stubs(tmp, profile):
    """Stand-in folders reporting ``profile``'s release (tools/mpstubs/<profile> when it exists;
    else, for 5.0, the 4.6 ones with version 5.0.0)."""
    if (STUBS / profile).is_dir():
        return [STUBS / profile, STUBS / "common"]
    five = tmp / "stubs50"
    five.mkdir()
    text = (STUBS / "4.6" / "_profile.py").read_text()
    (five / "_profile.py").write_text(re.sub(r"(?m)^VERSION = .*$", "VERSION = (5, 0, 0)", text))
    return [five, STUBS / "4.6", STUBS / "common"]


def stub_release(profile):
    if not (STUBS / profile).is_dir():
        return "5.0.0"
    text = (STUBS / profile / "_profile.py").read_text()
    return ".".join(re.search(r"(?m)^VERSION = \((\d+), (\d+), (\d+)\)", text).groups())


# The same with the flash a FAT file system (the unix port's own extmod/vfs_fat.c, FatFS as on
# the board) on a block device backed by a host file: its blocks, clusters and ENOSPC are real.
FAT_DEVICE = """
import os, sys
class BlockFile:
    def __init__(self, f, n):
        self.f = f
        self.n = n
    def readblocks(self, b, buf):
        self.f.seek(b * 512)
        self.f.readinto(buf)
    def writeblocks(self, b, buf):
        self.f.seek(b * 512)
        self.f.write(buf)
        self.f.flush()
    def ioctl(self, op, arg):
        if op == 4:
            return self.n
        if op == 5:
            return 512
        return 0
bdev = BlockFile(open(%r, "r+b"), %d)
if %r:
    os.VfsFat.mkfs(bdev)
mount = %r
os.umount("/")
os.mount(os.VfsFat(bdev), mount)
stubs = %r
for i, d in enumerate(stubs):
    os.mount(os.VfsPosix(d), "/.stubs/%%d" %% i)
os.chdir(mount)
sys.path[:] = ["/.stubs/%%d" %% i for i in range(len(stubs))] + %r
del mount, stubs, i, d
"""


class VirtualDevice:
    """``fat``: the flash is a FAT image of that many 512-byte blocks (``tmp/flash.img``), made
    at the first start; else the folder ``tmp/flash`` itself. ``restart()`` boots the same
    flash again; ``kill()`` cuts the power (the interpreter dies mid-statement)."""

    def __init__(self, tmp, stubs, profile="4.4", fat=None):
        self.profile = profile
        self.tmp = tmp
        self.stubs = stubs
        self.fat = fat
        self.root = tmp / "flash"
        self.root.mkdir(exist_ok=True)
        self.image = tmp / "flash.img"
        if fat and not self.image.exists():
            with open(self.image, "wb") as f:
                f.truncate(512 * fat)
            self._start(mkfs=True)
        else:
            self._start()

    def _start(self, mkfs=False):
        script = self.tmp / "device.py"
        if self.fat:
            script.write_text(FAT_DEVICE % (str(self.image), self.fat, mkfs,
                                            MOUNTS[self.profile], [str(s) for s in self.stubs],
                                            SYS_PATHS[self.profile]))
        else:
            script.write_text(DEVICE % (MOUNTS[self.profile], [str(s) for s in self.stubs],
                                        SYS_PATHS[self.profile]))
        self.port = str(self.tmp / "ttyV0")
        if Path(self.port).exists() or Path(self.port).is_symlink():
            os.remove(self.port)
        cmd = "%s -X heapsize=183K -i %s" % (MICROPYTHON, script)
        self.proc = subprocess.Popen(
            ["socat", "PTY,link=%s,raw,echo=0" % self.port, "EXEC:'%s',pty,raw,echo=0" % cmd],
            cwd=self.root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True)
        end = time.monotonic() + 10
        while not Path(self.port).exists():
            if time.monotonic() > end or self.proc.poll() is not None:
                raise RuntimeError("socat did not create %s" % self.port)
            time.sleep(0.05)
        time.sleep(0.3)     # let the interpreter reach its prompt

    def restart(self):
        self.close()
        self._start()

    def kill(self):
        """Power cut: socat and the interpreter die at once, whatever they were doing."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=10)

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)     # the interpreter, if socat left it
        except (ProcessLookupError, PermissionError):
            pass


@pytest.fixture(params=PROFILES)
def openmv_device(request, tmp_path):
    dev = VirtualDevice(tmp_path, profile_stubs(tmp_path, request.param), request.param)
    yield dev
    dev.close()


@pytest.fixture
def bare_device(tmp_path):
    dev = VirtualDevice(tmp_path, [])
    yield dev
    dev.close()


def test_deploy_copies_everything_and_hashes_match(openmv_device):
    lines = []
    got = deploy.deploy(openmv_device.port, resume=True, out=lines.append)
    root = openmv_device.root
    staged = {p: deploy.sha256(root / p) for p in got}
    assert got == staged                     # read back on the device = the files on its flash
    expected = {"main.py", "models/force.json", "models/terrain.json"}
    expected |= {"lib/" + p.name for p in (REPO / "board" / "lib").glob("*.py")}
    assert expected <= set(got)
    for task in ("force", "terrain"):
        name, src = deploy.model_source(deploy.sidecars()[task])
        assert got["models/" + name] == deploy.sha256(src)
    assert (root / "main.py").read_bytes() == (REPO / "board" / "main.py").read_bytes()
    release = stub_release(openmv_device.profile)
    flash_at = MOUNTS[openmv_device.profile]
    assert any("OpenMV %s (profile %s)" % (release, openmv_device.profile) in line
               and "flash at %s," % flash_at in line for line in lines), lines


def small_firmware(tmp):
    """A two-file board and one tiny model with its sidecar (fast to copy)."""
    board = tmp / "board"
    (board / "lib").mkdir(parents=True)
    (board / "main.py").write_text("import app\n")
    (board / "lib" / "app.py").write_text("def run():\n    return 42\n")
    models = tmp / "models"
    models.mkdir()
    (models / "tiny.tflite").write_bytes(bytes(range(256)) * 4)
    (models / "force.json").write_text('{"task": "force", "model": "tiny.tflite"}')
    return board, models


def test_deploy_mpy_keeps_main_py_and_removes_source_twins(openmv_device, tmp_path):
    board, models = small_firmware(tmp_path)
    (openmv_device.root / "lib").mkdir()
    (openmv_device.root / "lib" / "app.py").write_text("stale = 1\n")
    got = deploy.deploy(openmv_device.port, mpy=True, resume=True, board=board, models=models,
                        out=lambda s: None)
    assert sorted(got) == ["lib/app.mpy", "main.py", "models/force.json", "models/tiny.tflite"]
    assert not (openmv_device.root / "lib" / "app.py").exists()
    head = (openmv_device.root / "lib" / "app.mpy").read_bytes()[:4]
    assert head[:2] == b"M\x06"              # mpy v6 bytecode
    assert got["models/tiny.tflite"] == deploy.sha256(models / "tiny.tflite")


def test_not_openmv_firmware_is_named(bare_device):
    with pytest.raises(deploy.DeployError, match="not OpenMV firmware"):
        deploy.deploy(bare_device.port, resume=True, out=lambda s: None)


def test_missing_port_is_named(tmp_path):
    with pytest.raises(deploy.DeployError, match="does not exist"):
        deploy.deploy(str(tmp_path / "ttyACM9"), resume=True)
    with pytest.raises(deploy.DeployError, match="no port given"):
        deploy.deploy("", resume=True)


def test_unsupported_firmware_and_full_flash_are_named(openmv_device, monkeypatch):
    dev = deploy.Device(openmv_device.port, resume=True)
    info = deploy.check_device(dev, 1)
    assert info["profile"] == openmv_device.profile
    assert info["cwd"] == MOUNTS[openmv_device.profile]
    assert info["free"] > 0                  # statvfs("."): the flash, not the virtual root
    with pytest.raises(deploy.DeployError, match="free; delete"):
        deploy.check_device(dev, 1 << 60)
    # the virtual device's release, moved out of every supported range
    release = tuple(info["omv"])
    monkeypatch.setattr(deploy, "SUPPORTED", (("9.9", (9, 9, 0), (9, 9, 9)),))
    monkeypatch.setattr(deploy, "UNSUPPORTED", ((release, release, "a test release"),))
    with pytest.raises(deploy.DeployError, match=r"runs OpenMV %s, which is not supported: a test "
                       r"release\. Supported: 9\.9\.0-9\.9\.9 \(profile 9\.9\)" % re.escape(
                           ".".join(map(str, release)))):
        deploy.check_device(dev, 1)


@pytest.mark.parametrize("version, profile", [
    ((4, 4, 0), "4.4"), ((4, 4, 2), "4.4"), ((4, 5, 6), "4.6"), ((4, 6, 20), "4.6"),
    ((4, 7, 0), "4.6"), ((4, 8, 1), "4.6"), ((5, 0, 0), "5.0"), ((5, 0, 3), "5.0"),
    ((4, 3, 3), None), ((4, 4, 3), None), ((4, 5, 5), None), ((4, 9, 0), None), ((5, 1, 0), None),
])
def test_version_table(version, profile):
    assert deploy.profile_for(version) == profile
    if profile is None:
        assert deploy.why_unsupported(version) != "no profile covers it"
    assert deploy.supported_text() == ("4.4.0-4.4.2 (profile 4.4), 4.5.6-4.8.x (profile 4.6), "
                                       "5.0.0-5.0.x (profile 5.0)")


@pytest.mark.parametrize("profile", ["4.6", "5.0"])
def test_absolute_device_paths_fail_under_the_virtual_root(tmp_path, profile):
    """What the deploy did before (``statvfs("/")``, ``:/lib/...``) on a 4.6/5.0 layout."""
    device = VirtualDevice(tmp_path, profile_stubs(tmp_path, profile), profile)
    try:
        dev = deploy.Device(device.port, resume=True)
        assert dev.eval_json("import os, json\nprint(json.dumps(os.statvfs('/')))") == \
            [0] * 9 + [dev.eval_json("import os, json\nprint(json.dumps(os.statvfs('/')[9]))")]
        src = tmp_path / "x.py"
        src.write_text("X = 1\n")
        with pytest.raises(deploy.DeployError):
            dev.run(["fs", "cp", str(src), ":/lib/x.py"])
        dev.run(["fs", "mkdir", ":lib"], ["fs", "cp", str(src), ":lib/x.py"])
        assert (device.root / "lib" / "x.py").read_text() == "X = 1\n"
    finally:
        device.close()


def test_hello_request_never_carries_ctrl_c():
    from tools.pawlink.protocol import P

    for seq in range(0, 0x10000, 997):
        frame = deploy.hello_request(seq)
        assert 3 not in frame
        assert frame[3] == P.REQUEST and frame[12] == P.REQ_HELLO


def test_sidecar_without_model_file_is_named(tmp_path):
    (tmp_path / "force.json").write_text('{"model": "nothere.tflite"}')
    with pytest.raises(deploy.DeployError, match="nothere.tflite not found"):
        deploy.model_source(tmp_path / "force.json")


def test_hello_is_read_from_the_board_link_bytes():
    from host_emulator import boardlib

    link = boardlib.load("link", flash=REPO / "board")

    class Port:
        out = bytearray()

        def write(self, b):
            self.out += bytes(b)
            return len(b)

        def any(self):
            return 0

        def read(self, n=None):
            return None

    port = Port()
    link.Link(port).hello(5, "1.0.0", "4.4.2 tf", {"force": bytes(range(32))}, ["a", "b"])
    data = b"MicroPython noise\r\n" + bytes(port.out)
    chunks = [data[i:i + 7] for i in range(0, len(data), 7)]
    assert deploy.read_hello(chunks) == (
        "hello: firmware 1.0.0, profile 4.4.2 tf, models: force 000102030405..; "
        "terrain labels a/b")
    assert deploy.read_hello([b"no frames here"]) is None


def test_busy_port_is_named(openmv_device):
    import serial

    with serial.Serial(openmv_device.port, exclusive=True):
        with pytest.raises(deploy.DeployError, match="is busy"):
            deploy.deploy(openmv_device.port, resume=True, out=lambda s: None)


# -- a deploy that leaves the device usable whatever happens (issue 12, point 4) -----------------

SHARED = REPO.parent / "shared"
needs_reference = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                     reason="../shared/reference_models is absent")


def test_a_port_that_does_not_exist_is_not_called_busy():
    with pytest.raises(deploy.DeployError, match="COM9 does not exist"):
        deploy.deploy("COM9", resume=True, out=lambda s: None)


def old_firmware(tmp):
    """An earlier firmware: this board with another version, a module and a config.json the new
    one does not carry; the published force model (another file name) and the trained terrain
    model (the same file: not copied again)."""
    board = tmp / "old_board"
    shutil.copytree(REPO / "board", board, ignore=shutil.ignore_patterns("__pycache__"))
    status = board / "lib" / "status.py"        # where the firmware's version is stated
    text = status.read_text()
    assert 'FW_VERSION = "1.1.0"' in text
    status.write_text(text.replace('FW_VERSION = "1.1.0"', 'FW_VERSION = "0.9.0"'))
    (board / "lib" / "old_helper.py").write_text("X = 1\n")
    (board / "config.json").write_text('{"status_ms": 1000}')
    models = tmp / "old_models"
    models.mkdir()
    shutil.copy(REPO / "models" / "reference" / "force.json", models / "force.json")
    for name in ("terrain.json", "terrain.tflite"):
        shutil.copy(REPO / "models" / name, models / name)
    return board, models


def image(root):
    """{flash path: sha256} of the firmware on a flash folder (the staging folder left out)."""
    out = {}
    for path in sorted(Path(root).rglob("*")):
        rel = path.relative_to(root).as_posix()
        if path.is_file() and not rel.startswith(".deploy"):
            out[rel] = deploy.sha256(path)
    return out


def deploy_process(port):
    return subprocess.Popen([sys.executable, "-m", "tools.deploy", "--port", port, "--resume"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def boots_into(root, profile):
    """Boot the flash under the emulator (main.py finishes a committed deploy first): the hello's
    firmware version and the files the flash then holds."""
    from tools import emulate
    result, rec, _ = emulate.run(profile, seconds=1.6, flash=str(root))
    assert result.exit_code == 0, result.error
    hello = rec.of("hello")
    assert hello, "the board did not boot"
    return hello[0].fw_version, image(root)


KILLS = {"4.4": 7, "4.6": 7, "5.0": 6}          # 20 kill points in all


@needs_reference
@pytest.mark.parametrize("profile", PROFILES)
def test_a_deploy_killed_anywhere_boots_the_old_or_the_new_firmware(tmp_path, profile):
    board, models = old_firmware(tmp_path)
    dev = VirtualDevice(tmp_path, profile_stubs(tmp_path, profile), profile)
    try:
        deploy.deploy(dev.port, resume=True, board=board, models=models, out=lambda s: None)
        old = image(dev.root)
        dev.close()
        saved = tmp_path / "old_flash"
        shutil.copytree(dev.root, saved)

        def fresh():
            dev.close()
            shutil.rmtree(dev.root)
            shutil.copytree(saved, dev.root)
            dev.restart()

        # the whole new deploy once: how long it takes, what it leaves
        fresh()
        t0 = time.monotonic()
        proc = deploy_process(dev.port)
        stdout, stderr = proc.communicate(timeout=300)
        full = time.monotonic() - t0
        assert proc.returncode == 0, stderr
        assert "removed 3 file(s) of an earlier deploy: config.json, lib/old_helper.py, " \
               "models/Model_30x45_0.tflite" in stdout, stdout
        new = image(dev.root)
        assert "config.json" not in new and new != old
        # one random point in each of KILLS equal slices of the deploy's time: the whole deploy
        # is covered, its end (commit, moves) included
        rng = random.Random(12 + PROFILES.index(profile))
        n = KILLS[profile]
        seen = []
        for at in [full * (k + rng.random()) / n for k in range(n)]:
            fresh()
            proc = deploy_process(dev.port)
            time.sleep(at)
            os.killpg(proc.pid, signal.SIGKILL)     # the host dies ...
            dev.kill()                              # ... and the board loses power with it
            proc.wait(timeout=10)
            version, files = boots_into(dev.root, profile)
            if files == old:
                assert version == "0.9.0"
                seen.append((round(at, 2), "old"))
            else:
                assert files == new, (at, sorted(set(files.items()) ^ set(new.items())))
                assert version == "1.1.0"
                seen.append((round(at, 2), "new"))
        # and a deploy after the last cut finishes cleanly
        dev.restart()
        got = deploy.deploy(dev.port, resume=True, out=lambda s: None)
        assert image(dev.root) == new and set(got) == set(new)
        print("kill points (s of %.1f): %s" % (full, seen))
    finally:
        dev.close()


def fill(d, bsize, blocks):
    d.run(["exec", "f = open('filler.bin', 'wb')\nb = bytes(%d)\nfor i in range(%d):\n"
                   "    f.write(b)\nf.close()\n" % (bsize, blocks)])


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_a_nearly_full_flash_is_refused_in_blocks_before_a_byte_is_copied(tmp_path, profile):
    dev = VirtualDevice(tmp_path, profile_stubs(tmp_path, profile), profile, fat=2048)
    try:
        files = deploy.stage(tmp_path / "image")
        sizes = [f.stat().st_size for _, f in files]
        d = deploy.Device(dev.port, resume=True)
        info = d.eval_json(deploy.PROBE)
        bsize = info["bsize"]
        need = deploy.blocks_needed(sizes, bsize)
        fill(d, bsize, info["bfree"] - need + 1)
        info = d.eval_json(deploy.PROBE)
        assert info["bfree"] < need and sum(sizes) <= info["bfree"] * bsize   # bytes would fit
        with pytest.raises(deploy.DeployError) as err:
            deploy.deploy(dev.port, resume=True, out=lambda s: None)
        assert "need %d blocks of %d bytes" % (need, bsize) in str(err.value)
        assert "\n" not in str(err.value)
        after = d.eval_json(deploy.PROBE)
        assert after["files"] == {} and not after["staging"]
    finally:
        dev.close()


@pytest.mark.parametrize("profile", ["4.6"])
def test_a_copy_that_fails_midway_leaves_the_old_firmware(tmp_path, profile, monkeypatch):
    dev = VirtualDevice(tmp_path, profile_stubs(tmp_path, profile), profile, fat=2048)
    try:
        board, models = small_firmware(tmp_path)
        deploy.deploy(dev.port, resume=True, board=board, models=models, out=lambda s: None)
        d = deploy.Device(dev.port, resume=True)
        before = d.eval_json(deploy.PROBE)
        fill(d, before["bsize"], before["bfree"] - 60)      # room for a part of the new files
        monkeypatch.setattr(deploy, "blocks_needed", lambda sizes, bsize: 0)   # check defeated
        with pytest.raises(deploy.DeployError) as err:
            deploy.deploy(dev.port, resume=True, out=lambda s: None)
        text = str(err.value)
        assert text.startswith("copying the new files: ") and "\n" not in text
        assert text.endswith("nothing was changed, the device keeps its previous firmware")
        after = d.eval_json(deploy.PROBE)
        assert after["files"] == before["files"] and not after["staging"]
    finally:
        dev.close()


def test_deploy_mpy_refuses_a_file_the_device_would_not_import(openmv_device, tmp_path):
    # native code makes mpy-cross write an arch and a sub-version: 4.4 (MicroPython 1.19) reads
    # them as feature flags and refuses it; the virtual device's interpreter is x64, so 4.6 and
    # 5.0 refuse its arch (tools.flash.mpy_refusal; tests/test_fw_compile.py has each rule)
    board, models = small_firmware(tmp_path)
    (board / "lib" / "app.py").write_text("import micropython\n@micropython.native\n"
                                          "def f(x):\n    return x + 1\n")
    with pytest.raises(deploy.DeployError,
                       match=r"^lib/app\.mpy: OpenMV .* would refuse it: incompatible .mpy"):
        deploy.deploy(openmv_device.port, mpy=True, resume=True, board=board, models=models,
                      out=lambda s: None)
    assert not (openmv_device.root / "lib").exists()           # nothing was copied
    assert not (openmv_device.root / ".deploy").exists()

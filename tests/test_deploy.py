"""End-to-end deploy against a virtual device: the MicroPython unix port behind a pty (socat),
driven by the real mpremote with ``resume`` (the unix port exits on soft reset)."""
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tools import deploy

REPO = Path(__file__).resolve().parents[1]
MICROPYTHON = Path(sys.executable).parent / "micropython"
STUBS = REPO / "tools" / "mpstubs"

pytestmark = pytest.mark.skipif(shutil.which("socat") is None,
                                reason="socat is not installed (apt-get install socat)")

# The device's folder becomes its VFS root, so "/main.py" lands in it and nowhere else; the
# OpenMV stand-ins (for the omv check) are mounted at /.stubs when given.
DEVICE = """
import os, sys
root = os.getcwd()
os.umount("/")
os.mount(os.VfsPosix(root), "/")
stubs = %r
for i, d in enumerate(stubs):
    os.mount(os.VfsPosix(d), "/.stubs/%%d" %% i)
os.chdir("/")
sys.path[:] = [""] + ["/.stubs/%%d" %% i for i in range(len(stubs))] + ["/lib"]
del root, stubs, i, d
"""


class VirtualDevice:
    def __init__(self, tmp, stubs):
        self.root = tmp / "flash"
        self.root.mkdir()
        script = tmp / "device.py"
        script.write_text(DEVICE % [str(s) for s in stubs])
        self.port = str(tmp / "ttyV0")
        cmd = "%s -X heapsize=183K -i %s" % (MICROPYTHON, script)
        self.proc = subprocess.Popen(
            ["socat", "PTY,link=%s,raw,echo=0" % self.port, "EXEC:'%s',pty,raw,echo=0" % cmd],
            cwd=self.root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.monotonic() + 10
        while not Path(self.port).exists():
            if time.monotonic() > end or self.proc.poll() is not None:
                raise RuntimeError("socat did not create %s" % self.port)
            time.sleep(0.05)
        time.sleep(0.3)     # let the interpreter reach its prompt

    def close(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)


@pytest.fixture
def openmv_device(tmp_path):
    dev = VirtualDevice(tmp_path, [STUBS / "4.4", STUBS / "common"])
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
    staged = {p: deploy.sha256(root / p.lstrip("/")) for p in got}
    assert got == staged                     # read back on the device = the files on its flash
    expected = {"/main.py", "/models/force.json", "/models/terrain.json"}
    expected |= {"/lib/" + p.name for p in (REPO / "board" / "lib").glob("*.py")}
    assert expected <= set(got)
    for task in ("force", "terrain"):
        name, src = deploy.model_source(deploy.sidecars()[task])
        assert got["/models/" + name] == deploy.sha256(src)
    assert (root / "main.py").read_bytes() == (REPO / "board" / "main.py").read_bytes()
    assert any("OpenMV 4.4.2" in line for line in lines)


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
    assert sorted(got) == ["/lib/app.mpy", "/main.py", "/models/force.json",
                           "/models/tiny.tflite"]
    assert not (openmv_device.root / "lib" / "app.py").exists()
    head = (openmv_device.root / "lib" / "app.mpy").read_bytes()[:4]
    assert head[:2] == b"M\x06"              # mpy v6 bytecode
    assert got["/models/tiny.tflite"] == deploy.sha256(models / "tiny.tflite")


def test_not_openmv_firmware_is_named(bare_device):
    with pytest.raises(deploy.DeployError, match="not OpenMV firmware"):
        deploy.deploy(bare_device.port, resume=True, out=lambda s: None)


def test_missing_port_is_named(tmp_path):
    with pytest.raises(deploy.DeployError, match="does not exist"):
        deploy.deploy(str(tmp_path / "ttyACM9"), resume=True)
    with pytest.raises(deploy.DeployError, match="no port given"):
        deploy.deploy("", resume=True)


def test_old_firmware_and_full_flash_are_named(openmv_device, monkeypatch):
    dev = deploy.Device(openmv_device.port, resume=True)
    # the virtual device reports 4.4.2 (tools/mpstubs/4.4); move the supported ranges around it
    monkeypatch.setattr(deploy, "SUPPORTED", (((4, 5, 6), (4, 99, 99)),))
    monkeypatch.setattr(deploy, "MIN_FIRMWARE", (4, 5, 6))
    with pytest.raises(deploy.DeployError, match="4.4.2; the oldest supported is 4.5.6"):
        deploy.check_device(dev, 1)
    monkeypatch.setattr(deploy, "SUPPORTED", (((4, 0, 0), (4, 4, 1)), ((4, 5, 6), (4, 9, 9))))
    monkeypatch.setattr(deploy, "MIN_FIRMWARE", (4, 0, 0))
    with pytest.raises(deploy.DeployError, match="4.4.2; no profile covers it"):
        deploy.check_device(dev, 1)
    monkeypatch.undo()
    assert deploy.check_device(dev, 1)["omv"] == [4, 4, 2]
    with pytest.raises(deploy.DeployError, match="free; delete"):
        deploy.check_device(dev, 1 << 60)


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

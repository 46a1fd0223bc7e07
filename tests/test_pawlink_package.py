"""pawlink installs on its own (issue 15, point 1): a wheel built from ``tools/pawlink`` goes into
a fresh venv outside the repository, and its ``pawlink`` command decodes a recorded log and
records a pty, with nothing of the repository, the emulator, numpy or TensorFlow importable.

Offline: the wheel is built with the build backend already in .venv (``--no-build-isolation
--no-index``); the fresh venv has no pip of its own and sees exactly pawlink's declared
dependencies, linked from .venv's site-packages (pip checks them, ``--no-index``).
"""
import csv
import importlib.metadata as md
import os
import select
import subprocess
import sys
import threading
import time
import tomllib
import tty
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from tests.test_pawlink import walk_log
from tools.pawlink.record import read_mcap

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def run(cmd, timeout=300, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout,
                          **kw)
    assert proc.returncode == 0, "%s\n%s%s" % (cmd, proc.stdout, proc.stderr)
    return proc


def requirement_closure(names):
    """The installed distributions these requirement strings need, transitively."""
    seen, todo = {}, [Requirement(n) for n in names]
    while todo:
        req = todo.pop()
        if req.marker is not None and not req.marker.evaluate({"extra": ""}):
            continue
        dist = md.distribution(req.name)
        key = dist.metadata["Name"].lower()
        if key in seen:
            continue
        seen[key] = dist
        todo += [Requirement(r) for r in dist.requires or ()]
    return seen


def link_distributions(dists, site):
    """Symlink each distribution's top-level files and dist-info into ``site``."""
    site.mkdir()
    for dist in dists.values():
        base = Path(dist.locate_file(""))
        for top in {Path(f).parts[0] for f in dist.files or ()}:
            if top == ".." or top == "__pycache__" or (site / top).exists():
                continue
            (site / top).symlink_to(base / top)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv, wheel): pawlink's wheel installed into a venv in a temporary folder."""
    tmp = tmp_path_factory.mktemp("pawlink_pkg")
    dist = tmp / "dist"
    run([PY, "-m", "pip", "wheel", "--no-index", "--no-build-isolation", "--no-deps",
         "--no-cache-dir", "-q", "-w", dist, ROOT / "tools" / "pawlink"])
    wheel, = dist.glob("pawlink-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        meta = zf.read(next(n for n in zf.namelist() if n.endswith("/METADATA"))).decode()
    requires = [line.split(":", 1)[1].strip() for line in meta.splitlines()
                if line.startswith("Requires-Dist:")]
    deps = requirement_closure(requires)
    link_distributions(deps, tmp / "deps")
    venv = tmp / "venv"
    run([sys._base_executable, "-m", "venv", "--without-pip", venv])
    vpy = venv / "bin" / "python"
    purelib = run([vpy, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
    Path(purelib.stdout.strip(), "_pawlink_deps.pth").write_text(str(tmp / "deps") + "\n")
    run([PY, "-m", "pip", "--python", vpy, "install", "--no-index", "--no-cache-dir", "-q",
         wheel])
    return venv, wheel, sorted(deps)


def clean_env():
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    return env


def pawlink(venv, *args, cwd, timeout=120):
    return subprocess.run([str(venv / "bin" / "pawlink")] + [str(a) for a in args], cwd=cwd,
                          env=clean_env(), capture_output=True, text=True, timeout=timeout)


def test_the_wheel_carries_the_firmwares_wire_files_unchanged(installed):
    _, wheel, deps = installed
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        assert zf.read("pawlink/_wire.py") == (ROOT / "board/lib/protocol.py").read_bytes()
        assert zf.read("pawlink/_faults.py") == (ROOT / "board/lib/faults.py").read_bytes()
    modules = {n for n in names if n.startswith("pawlink/")}
    assert modules == {"pawlink/%s" % p.name for p in (ROOT / "tools/pawlink").glob("*.py")} | {
        "pawlink/_wire.py", "pawlink/_faults.py"}
    # its own small set: serial, MCAP (ROS 2), the terminal view; foxglove only as an extra
    assert {"pyserial", "mcap", "mcap-ros2-support", "rich"} <= set(deps)
    assert not {"numpy", "tflite-micro", "tensorflow", "foxglove-sdk"} & set(deps)


def test_import_pawlink_outside_the_repository_needs_no_emulator(installed, tmp_path):
    venv, _, _ = installed
    code = ("import sys, pawlink, pawlink.record, pawlink.monitor, pawlink.protocol as p\n"
            "assert pawlink.__file__.startswith(sys.prefix), pawlink.__file__\n"
            "assert p.P.__name__ == 'pawlink._wire' and p.BOARD_DIR is None\n"
            "assert p.fault_names(0x9) == ['config', 'camera']\n"
            "from pawlink.decoder import decode_bytes\n"
            "msgs, _ = decode_bytes(p.encode(p.P.REQUEST, 1, 0, bytes([p.P.REQ_STATUS])))\n"
            "assert [(m.kind, m.request) for m in msgs] == [('request', 'status')], msgs\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('tools', 'host_emulator', 'numpy', 'tensorflow', 'tflite_micro', 'micropython')]\n"
            "assert not bad, bad\n"
            "for name in ('tools', 'host_emulator', 'numpy'):\n"
            "    try:\n"
            "        __import__(name)\n"
            "    except ImportError:\n"
            "        continue\n"
            "    raise SystemExit(name + ' is importable')\n"
            "print(pawlink.__version__)\n")
    proc = subprocess.run([str(venv / "bin" / "python"), "-c", code], cwd=tmp_path,
                          env=clean_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "1.0.0"


def test_installed_pawlink_decodes_a_recorded_log_as_the_repository_does(installed, tmp_path):
    venv, _, _ = installed
    log = tmp_path / "walk.bin"
    log.write_bytes(walk_log())
    proc = pawlink(venv, "decode", log, "--csv", "installed.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((tmp_path / "installed.csv").open()))
    kinds = [r["type"] for r in rows]
    assert kinds.count("hello") == 1 and kinds.count("force") == 200
    assert next(r for r in rows if r["type"] == "status")["fault_names"] == "camera"
    run([PY, "-m", "tools.pawlink", "decode", log, "--csv", tmp_path / "repo.csv"], cwd=ROOT)
    assert (tmp_path / "installed.csv").read_text() == (tmp_path / "repo.csv").read_text()


def test_installed_pawlink_records_a_pty(installed, tmp_path):
    venv, _, _ = installed
    master, slave = os.openpty()
    tty.setraw(slave)               # the test keeps the slave open: nothing is lost before
    data = walk_log()               # pawlink opens it
    sent = threading.Event()

    def device():
        # answer the client's hello request, then stream the firmware's bytes paced
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if select.select([master], [], [], 0.1)[0] and os.read(master, 256):
                break
        for i in range(0, len(data), 256):
            os.write(master, data[i:i + 256])
            time.sleep(0.005)
        sent.set()
        while select.select([master], [], [], 0.2)[0]:
            try:
                os.read(master, 256)
            except OSError:
                break

    feeder = threading.Thread(target=device, daemon=True)
    feeder.start()
    try:
        proc = pawlink(venv, "record", os.ttyname(slave), "--out", "walk.mcap", "--duration",
                       "4", "--frame-id", "lf_foot", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert sent.is_set()
    finally:
        feeder.join(timeout=5)
        os.close(slave)
        os.close(master)
    topics = [topic for topic, _, _ in read_mcap(tmp_path / "walk.mcap")]
    assert topics.count("/paw/hello") == 1 and topics.count("/paw/force") == 200
    force = next(m for t, m, _ in read_mcap(tmp_path / "walk.mcap") if t == "/paw/force")
    assert force.header.frame_id == "lf_foot"


def test_serve_without_its_extra_says_what_to_install(installed, tmp_path):
    venv, _, _ = installed
    proc = pawlink(venv, "serve", "/dev/null", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == ("error: serve needs the foxglove-sdk package: pip install "
                                   "'pawlink[serve]' (or pip install foxglove-sdk)")


def test_the_pinned_set_is_the_declared_one_and_is_what_the_venv_runs():
    """requirements/pawlink.txt pins every dependency of tools/pawlink/pyproject.toml (the serve
    extra included) within its declared range, and the light venv has those versions."""
    project = tomllib.loads((ROOT / "tools/pawlink/pyproject.toml").read_text())["project"]
    declared = [Requirement(r) for r in project["dependencies"]
                + project["optional-dependencies"]["serve"]]
    pins = {}
    for line in (ROOT / "requirements/pawlink.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[canonicalize_name(name)] = version
    assert set(pins) == {canonicalize_name(r.name) for r in declared}
    for req in declared:
        pin = pins[canonicalize_name(req.name)]
        assert req.specifier.contains(pin), "%s: pinned %s outside %s" % (req.name, pin,
                                                                         req.specifier)
        assert md.version(req.name) == pin, "%s: .venv has %s, pinned %s" % (
            req.name, md.version(req.name), pin)

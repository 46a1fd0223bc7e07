"""Property-based campaign against the firmware's inputs (issue 12, point 3).

Arbitrary bytes and structured mutations of the valid files go in as ``config.json``, as each
sidecar and as each model, and the real firmware boots on them under the emulator on a profile
drawn at random. The invariant: within 1 s of the hello a status message names the fault (the
file, or the field), and the task the file does not feed keeps streaming. The parsing code
also runs on the real MicroPython unix port at the board's 183K heap, where it must never
raise. And the loop: injected exceptions in any set of tasks, on every pass, never stop the
status or the tasks left alone.

Bounded in CI: ``PAW_CAMPAIGN_EXAMPLES`` examples per property (default 5, derandomised, so
a CI run is repeatable); ``make bench`` runs ``tools/benchmarks/campaign.py`` with many more
and a random seed.
"""
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from host_emulator import boardlib, runtime
from tests.helpers import MICROPYTHON, STUBS
from tools import emulate

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")
SHARED = REPO.parent / "shared"
pytestmark = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                reason="../shared/reference_models is absent")
EXAMPLES = int(os.environ.get("PAW_CAMPAIGN_EXAMPLES", "5"))
RANDOM = os.environ.get("PAW_CAMPAIGN_RANDOM") == "1"
SECONDS = 2.6                   # boot (~0.4 s) + two status periods
CAMPAIGN = settings(max_examples=EXAMPLES, deadline=None, derandomize=not RANDOM,
                    database=None, suppress_health_check=list(HealthCheck))
PROFILES = ("4.4", "4.6", "5.0")


def _board(name):
    return boardlib.load(name, flash=BOARD, device=runtime.Device("4.4"))


F = _board("faults")
CFG = _board("paw_config")


class Flash:
    """One staged flash, restored before every example."""

    def __init__(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="paw-campaign-")
        self.pristine = Path(self.tmp.name) / "pristine"
        self.pristine.mkdir()
        emulate.stage(str(self.pristine))
        self.path = Path(self.tmp.name) / "flash"

    def fresh(self):
        if self.path.exists():
            shutil.rmtree(self.path)
        shutil.copytree(self.pristine, self.path)
        return self.path

    def sidecar(self, task):
        return json.loads((self.pristine / "models" / (task + ".json")).read_text())

    def model(self, task):
        c = self.sidecar(task)
        return c["model"], (self.pristine / "models" / c["model"]).read_bytes()

    def close(self):
        self.tmp.cleanup()


@pytest.fixture(scope="module")
def flash():
    f = Flash()
    yield f
    f.close()


def boot(flash_path, profile):
    result, rec, _ = emulate.run(profile, seconds=SECONDS, flash=str(flash_path))
    assert result.exit_code == 0, result.error
    hello = rec.of("hello")
    assert hello, "no hello"
    status = rec.of("status")
    assert status, "no status"
    first = status[0]
    assert first.t_device_us - hello[0].t_device_us <= 1_000_000, "no status within 1 s"
    return rec, hello[0], first


# -- strategies -------------------------------------------------------------------------------

JSON_LEAF = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                      st.floats(allow_nan=False, allow_infinity=False),
                      st.sampled_from(["1e999", "-1e999"]).map(lambda s: _Raw(s)),
                      st.text(max_size=40))


class _Raw:
    """A number literal written as is (1e999: the overflow JSON has no other way to say)."""

    def __init__(self, text):
        self.text = text


def dump(value):
    raws = []

    def enc(v):
        if isinstance(v, _Raw):
            raws.append(v.text)
            return "@@RAW%d@@" % (len(raws) - 1)
        if isinstance(v, dict):
            return {k: enc(x) for k, x in v.items()}
        if isinstance(v, list):
            return [enc(x) for x in v]
        return v
    text = json.dumps(enc(value))
    for i, raw in enumerate(raws):
        text = text.replace('"@@RAW%d@@"' % i, raw)
    return text


JSON = st.recursive(JSON_LEAF, lambda inner: st.one_of(
    st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=12), inner, max_size=6)),
    max_leaves=20)


def paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from paths(v, prefix + (k,))


@st.composite
def mutated(draw, valid):
    """A valid JSON object with a few of its entries replaced, deleted or added."""
    doc = json.loads(json.dumps(valid))
    for _ in range(draw(st.integers(1, 3))):
        keys = list(paths(doc))
        if not keys:
            break
        path = draw(st.sampled_from(keys))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["set", "delete", "add", "list"]))
        if op == "set":
            parent[path[-1]] = draw(JSON)
        elif op == "delete":
            del parent[path[-1]]
        elif op == "add":
            parent[draw(st.text(min_size=1, max_size=10))] = draw(JSON)
        elif isinstance(parent[path[-1]], list) and parent[path[-1]]:
            lst = parent[path[-1]]
            i = draw(st.integers(0, len(lst) - 1))
            lst[i] = draw(JSON_LEAF)
            if draw(st.booleans()):
                lst.pop()
    return dump(doc).encode()


def file_bytes(valid_text):
    """Arbitrary bytes, the valid text cut short, or a structured mutation of it."""
    return st.one_of(
        st.binary(max_size=3000),
        st.integers(0, max(0, len(valid_text) - 1)).map(lambda n: valid_text[:n]),
        st.builds(lambda a, i, b: a[:i] + b + a[i + len(b):], st.just(valid_text),
                  st.integers(0, len(valid_text)), st.binary(min_size=1, max_size=8)),
    )


# -- config.json ------------------------------------------------------------------------------

VALID_CONFIG = json.dumps(CFG.DEFAULTS).encode()


@CAMPAIGN
@given(data=st.one_of(file_bytes(VALID_CONFIG), mutated(CFG.DEFAULTS),
                      st.binary(min_size=4097, max_size=9000)),
       profile=st.sampled_from(PROFILES))
def test_any_config_json(flash, data, profile):
    path = flash.fresh()
    (path / "config.json").write_bytes(data)
    rec, hello, first = boot(path, profile)
    if len(data) > CFG.MAX_BYTES:
        problem, cfg = "config.json: %d bytes, at most 4096" % len(data), CFG.DEFAULTS
    else:
        try:
            cfg, problem = CFG.parse(data.decode())
        except UnicodeDecodeError:
            cfg, problem = CFG.DEFAULTS, "config.json: not UTF-8"
    if problem:
        assert first.faults & F.CONFIG, problem
        assert first.fault_text.startswith(problem[:20]) or ("; " + problem[:20]) in \
            first.fault_text, (problem, first.fault_text)
    elif first.faults & F.CONFIG:
        assert "uart: " in first.fault_text       # a UART that does not exist: USB instead
    if cfg["mode"] == "run" and cfg["link"] == "usb" and cfg["tasks"]["force"]:
        assert len(rec.of("force")) > 43, "force stopped"


# -- sidecars and models ----------------------------------------------------------------------

def _expect_task_fault(rec, hello, first, task):
    """The fault is named at once, and the other task streams."""
    bit = F.FORCE_MODEL if task == "force" else F.TERRAIN_MODEL
    if task in hello.models:        # the file was still valid: the task runs or names its fault
        ok = rec.of(task) or any(m.faults & (bit | F.LOOP) for m in rec.of("status"))
        assert ok, "%s neither streams nor reports a fault" % task
    else:
        assert first.faults & bit, first.fault_text
        assert first.fault_text.split(":")[0].endswith((".json", ".tflite")), first.fault_text
    other = "terrain" if task == "force" else "force"
    need = 1 if other == "terrain" else 43
    assert len(rec.of(other)) >= need, "%s stopped" % other


@pytest.mark.parametrize("task", ["force", "terrain"])
@CAMPAIGN
@given(data=st.data(), profile=st.sampled_from(PROFILES))
def test_any_sidecar(flash, task, data, profile):
    valid = flash.sidecar(task)
    raw = data.draw(st.one_of(file_bytes(json.dumps(valid).encode()), mutated(valid)))
    path = flash.fresh()
    (path / "models" / (task + ".json")).write_bytes(raw)
    rec, hello, first = boot(path, profile)
    _expect_task_fault(rec, hello, first, task)


@pytest.mark.parametrize("task", ["force", "terrain"])
@CAMPAIGN
@given(data=st.data(), profile=st.sampled_from(PROFILES), matched=st.booleans())
def test_any_model(flash, task, data, profile, matched):
    """``matched``: the sidecar's sha256 and size are updated to the new bytes, so the firmware
    really loads them (otherwise the hash check alone must catch them)."""
    name, valid = flash.model(task)
    raw = data.draw(st.one_of(
        st.binary(max_size=4000),
        st.integers(0, len(valid) - 1).map(lambda n: valid[:n]),
        st.builds(lambda i, b: valid[:i] + b + valid[i + len(b):],
                  st.integers(0, len(valid) - 1), st.binary(min_size=1, max_size=4))))
    path = flash.fresh()
    (path / "models" / name).write_bytes(raw)
    if matched:
        c = flash.sidecar(task)
        c["sha256"] = hashlib.sha256(raw).hexdigest()
        c["model_bytes"] = max(1, len(raw))
        (path / "models" / (task + ".json")).write_text(json.dumps(c))
    rec, hello, first = boot(path, profile)
    _expect_task_fault(rec, hello, first, task)


# -- the parsing code on the real interpreter at 183K -----------------------------------------

PARSE = """
import json, os
import paw_config, sidecar
out = []
for name in sorted(os.listdir("cases")):
    path = "cases/" + name
    try:
        cfg, problem = paw_config.load(path)
        c = "ok" if problem is None else problem
    except BaseException as e:
        c = "RAISED %s %s" % (type(e).__name__, e)
    try:
        sidecar.read(path, "force" if name.startswith("f") else "terrain")
        s = "ok"
    except sidecar.SidecarError as e:
        s = str(e)
    except BaseException as e:
        s = "RAISED %s %s" % (type(e).__name__, e)
    out.append([name, c, s])
print(json.dumps(out))
"""


@CAMPAIGN
@given(cases=st.lists(st.one_of(st.binary(max_size=2000), file_bytes(VALID_CONFIG),
                                mutated(CFG.DEFAULTS), st.binary(min_size=20000,
                                                                 max_size=420000)),
                      min_size=8, max_size=8))
def test_parsers_never_raise_on_micropython_at_183k(cases):
    if not MICROPYTHON.exists():
        pytest.skip("no MicroPython unix port")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "cases").mkdir()
        for i, raw in enumerate(cases):
            (tmp / "cases" / ("%s%02d.json" % ("ft"[i % 2], i))).write_bytes(raw)
        (tmp / "script.py").write_text(PARSE)
        path = ":".join(str(p) for p in (STUBS / "4.4", STUBS / "common", REPO / "board" / "lib"))
        proc = subprocess.run([str(MICROPYTHON), "-X", "heapsize=183K", "script.py"], cwd=tmp,
                              env={"MICROPYPATH": path}, capture_output=True, timeout=120)
        # MicroPython's json takes "\udc00" escapes: lone surrogates, not UTF-8, may be echoed
        stdout = proc.stdout.decode("utf-8", "replace")
        assert proc.returncode == 0, proc.stderr.decode("utf-8", "replace")[-2000:]
        for name, c, s in json.loads(stdout.strip().split("\n")[-1]):
            assert not c.startswith("RAISED") and not s.startswith("RAISED"), (name, c, s)
            assert c == "ok" or c.startswith("config.json: "), (name, c)
            assert all(" " <= ch <= "~" for ch in c), (name, c)   # fault texts are plain
            assert s == "ok" or s.startswith(name + ": "), (name, s)


# -- the loop: any set of tasks failing on every pass -------------------------------------------

INJECT = {
    "force": "a.force.estimate",
    "detector": "a.detector.process",
    "terrain": "a.terrain.step",
    "requests": "a.link.poll_request",
    "audio_check": "a.microphone.check",
    "terrain_message": "a.link.terrain",
}
ERRORS = ("ValueError('x')", "MemoryError()", "OSError(5)", "KeyError(1)", "ZeroDivisionError()",
          "IndexError('i')", "RuntimeError('r')", "TypeError('t')")
MAIN = """import sys
sys.path.append("lib")
import app
a = app.App()
{patches}
a.run()
"""


@CAMPAIGN
@given(failing=st.dictionaries(st.sampled_from(sorted(INJECT)), st.sampled_from(ERRORS),
                               min_size=1, max_size=3),
       profile=st.sampled_from(PROFILES))
def test_failing_tasks_never_stop_the_status_or_the_others(flash, failing, profile):
    patches = []
    for i, (task, exc) in enumerate(sorted(failing.items())):
        patches.append("def boom%d(*args, **kw):\n    raise %s\n%s = boom%d" % (
            i, exc, INJECT[task], i))
    path = flash.fresh()
    (path / "main.py").write_text(MAIN.format(patches="\n".join(patches)))
    rec, hello, first = boot(path, profile)
    status = rec.of("status")
    times = [m.t_device_us for m in status]
    assert len(status) >= 3 and max(np.diff(times)) < 1_100_000, times
    assert status[-1].loop_errors > 0 and status[-1].faults & F.LOOP
    if "force" not in failing:
        assert len(rec.of("force")) >= 80
    if not set(failing) & {"detector", "terrain", "terrain_message"}:
        assert rec.of("terrain"), "terrain stopped"

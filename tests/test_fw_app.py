"""The loop itself (board/lib/app.py) in short whole-firmware runs under the emulator: what it
does with the mode's frame results, the requests, the tasks switched off, and the order it
starts its parts in. The parts alone are tests/test_fw_app_parts.py's; the long walks and
the failing-task campaigns test_fw_loop.py's, test_fw_hardening.py's and
test_fw_campaign.py's."""
from pathlib import Path

import pytest

from host_emulator import boardlib, runtime, stimulus
from tests.helpers import run_on_device
from tools import emulate

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")
pytestmark = pytest.mark.skipif(not (REPO.parent / "shared" / "reference_models").exists(),
                                reason="../shared/reference_models is absent")
FRAME_US = 1e6 / 43


def _mod(name, profile="4.4"):
    return boardlib.load(name, flash=BOARD, device=runtime.Device(profile))


F = _mod("faults")
P = _mod("protocol")

NOT_FINITE = """import sys
sys.path.append("lib")
import app
a = app.App()
estimate = a.force.estimate
calls = [0]
def odd(img):
    calls[0] += 1
    v = estimate(img)
    if calls[0] == 20:
        return [float("inf"), v[1], v[2]]
    if calls[0] == 40:
        return [v[0], float("nan"), v[2]]
    if calls[0] == 60:
        return [v[0], v[1], -float("inf")]
    if calls[0] == 80:
        return [1e30, -1e30, 0.0]
    return v
a.force.estimate = odd
a.run()
"""


def test_a_force_result_that_is_not_finite_is_a_loop_error_and_not_sent(tmp_path):
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=3)
    rec = run_on_device(tmp_path, dev, main=NOT_FINITE)
    status = rec.of("status")
    last = status[-1]
    assert last.loop_errors == 3
    assert any(m.fault_text == "force: ValueError output not finite" for m in status)
    force = rec.of("force")
    assert not any(abs(m.fx) == float("inf") or m.fy != m.fy or abs(m.fz) == float("inf")
                   for m in force)
    sent = [m for m in force if m.t_device_us < last.t_device_us]
    assert len(sent) == last.frames - 3
    assert any(m.fx == pytest.approx(1e30, rel=1e-6) for m in force)     # large, but finite


def _request(t_us, seq, code):
    try:
        from tools.pawlink.protocol import encode
    except ImportError:                 # still the board's (host-only) encoder
        encode = P.encode
    frame = encode(P.REQUEST, seq, 0, bytes([code]))
    assert 3 not in frame               # Ctrl-C: USB_VCP would raise KeyboardInterrupt
    return (t_us, frame)


def test_requests_are_answered_in_order_and_a_clip_request_is_ignored_in_run_mode():
    rx = [_request(1_500_000, 0, P.REQ_AUDIO_CLIP), _request(1_600_000, 1, P.REQ_STATUS),
          _request(1_600_000, 2, P.REQ_HELLO), _request(1_700_000, 6, 99)]
    result, rec, _ = emulate.run("4.4", seconds=2.2, rx=rx)
    assert result.error is None
    assert rec.of("audio_clip") == []
    hellos = rec.of("hello")
    assert len(hellos) == 2 and 1_600_000 <= hellos[1].t_device_us < 1_650_000
    asked = [m for m in rec.of("status") if 1_600_000 <= m.t_device_us < 1_650_000]
    assert len(asked) == 1 and asked[0].t_device_us < hellos[1].t_device_us
    assert rec.of("status")[-1].loop_errors == 0 and rec.of("status")[-1].faults == 0


def test_a_clip_request_in_collection_mode_gets_the_clip():
    rx = [_request(1_500_000, 0, P.REQ_AUDIO_CLIP)]
    result, rec, _ = emulate.run("4.4", seconds=2, rx=rx, config={"mode": "collect"})
    assert result.error is None
    clips = rec.of("audio_clip")
    assert len(clips) >= 1 and clips[0].t_device_us >= 1_500_000
    assert rec.of("frame") and rec.of("force") == []


@pytest.mark.parametrize("force, terrain", [(False, True), (True, False), (False, False)])
def test_a_task_switched_off_opens_nothing_of_its_own(force, terrain):
    result, rec, _ = emulate.run("4.6", seconds=3,
                                 config={"tasks": {"force": force, "terrain": terrain}})
    assert result.error is None
    dev = result.device
    hello = rec.of("hello")[0]
    assert set(hello.models) == {n for n, on in (("force", force), ("terrain", terrain)) if on}
    last = rec.of("status")[-1]
    assert last.faults == 0 and last.loop_errors == 0, last.fault_text
    assert (len(rec.of("force")) > 80) == force
    assert (last.frames > 80) == force          # no camera without the force task
    assert (dev.stats["callbacks_delivered"] > 0) == terrain
    assert (last.audio_blocks > 0) == terrain
    status = [m.t_device_us for m in rec.of("status")]
    assert all(990_000 <= b - a <= 1_100_000 for a, b in zip(status[1:], status[2:]))
    if not terrain:
        assert rec.of("terrain") == []


PERIODS = """import sys
sys.path.append("lib")
import app
a = app.App()
print("PERIODS", a.status.period, a.idle.every)
"""


@pytest.mark.parametrize("status_ms", [1000, 250])
def test_the_status_and_the_idle_collection_share_the_status_period(tmp_path, status_ms):
    emulate.stage(str(tmp_path), {"status_ms": status_ms})
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=1.5)
    out = []
    dev.serial.sinks.append(lambda data, t: out.append(bytes(data)))
    run_on_device(tmp_path, dev, main=PERIODS, staged=True)
    text = b"".join(out).decode("latin-1")
    assert text[text.index("PERIODS"):].split()[1:3] == [str(status_ms * 1000)] * 2


def test_the_status_goes_out_on_its_period_and_the_loop_idles_to_the_next_frame():
    result, rec, _ = emulate.run("4.4", seconds=4, config={"status_ms": 500})
    status = [m.t_device_us for m in rec.of("status")]
    assert len(status) >= 7
    assert all(490_000 <= b - a <= 550_000 for a, b in zip(status[1:], status[2:]))
    assert result.summary["frames_dropped"] == 0
    assert 0.03 < result.summary["busy_fraction"] < 0.5       # idle between the frames


def test_a_watchdog_restart_is_said_in_the_hello_and_held_for_ten_status_periods(tmp_path):
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=12.5)
    dev.reset_cause = 3                 # WDT_RESET
    rec = run_on_device(tmp_path, dev)
    assert rec.of("hello")[0].reset_cause == "watchdog"
    status = rec.of("status")
    held = [bool(m.faults & F.WATCHDOG) for m in status]
    # the boot status and the next 8 carry it; the tenth period's status clears it
    assert held[:9] == [True] * 9 and not any(held[9:]) and len(held) >= 11, held
    assert status[0].fault_text == "restart: watchdog reset"


GUARDS = """import sys
sys.path.append("lib")
import app
a = app.App()
def boom(exc):
    def f(*args):
        raise exc
    return f
{patches}
for i in range(100):
    a.step()
a.status.hello()
print("TEXT", a.faults.text(400), "|", a.tasks.errors)
"""


@pytest.mark.parametrize("patches, texts", [
    ("a.force.estimate = boom(ValueError('f'))\na.terrain.step = boom(OSError(5))\n"
     "a.link.poll_request = boom(RuntimeError('r'))\na.microphone.check = boom(KeyError('s'))",
     ["force: ValueError f", "audio: OSError 5", "requests: RuntimeError r",
      "status: KeyError 's'"]),
    ("a.camera.capture = boom(MemoryError())\na.idle.idle = boom(IndexError('i'))\n"
     "a.link.hello = boom(TypeError('h'))",
     ["camera: MemoryError", "audio: IndexError i", "hello: TypeError h"]),
])
def test_each_task_fails_in_its_own_guard_under_its_own_name(tmp_path, patches, texts):
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=10)
    out = []
    dev.serial.sinks.append(lambda data, t: out.append(bytes(data)))
    run_on_device(tmp_path, dev, main=GUARDS.format(patches=patches))
    line = b"".join(out).decode("latin-1")
    line = line[line.index("TEXT "):].split("\n")[0]
    text, errors = line[5:].rsplit(" | ", 1)
    assert sorted(text.split("; ")) == sorted(texts), text
    assert int(errors) >= 100


def test_the_configured_uart_is_the_link_and_a_bad_one_falls_back_to_usb():
    result, rec, _ = emulate.run("4.4", seconds=2, config={
        "link": "uart", "uart": {"id": "LP1", "baud": 921600}})
    assert rec.of("status")[-1].faults == 0 and len(rec.of("force")) > 40
    assert result.device.state.get("uart") or result.summary["serial_tx_bytes"] > 0
    result, rec, _ = emulate.run("4.4", seconds=2, config={"link": "uart", "uart": {"id": 7}})
    last = rec.of("status")[-1]
    assert last.faults == F.CONFIG and last.fault_text == "uart: ValueError UART(7) doesn't exist"
    assert len(rec.of("force")) > 40


def test_an_unsupported_release_is_a_firmware_fault_and_the_firmware_runs_on(tmp_path):
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=2.5)
    # 4.4's facts under an older release number (Profile copies the facts it is given)
    dev.profile = type(dev.profile)(dict(vars(dev.profile)), version=(4, 3, 3),
                                    version_string="4.3.3")
    rec = run_on_device(tmp_path, dev)
    last = rec.of("status")[-1]
    assert last.faults == F.FIRMWARE and last.fault_text == "firmware: OpenMV 4.3.3 unsupported"
    assert len(rec.of("force")) > 40

"""Emulator core: time, micropython, gc, pyb, omv, audio (openmv_api.md sections 3 and 5)."""

import math
import textwrap
import wave

import numpy as np
import pytest

from host_emulator import runner, runtime
from host_emulator.openmv import utime
from host_emulator.profiles import NAMES as PROFILES


def run_board(tmp_path, code, firmware="4.4", seconds=None, **kwargs):
    """Run ``code`` as main.py; return (result, text the board sent over serial)."""
    script = tmp_path / "main.py"
    script.write_text(textwrap.dedent(code))
    sent = bytearray()
    result = runner.run(str(script), firmware=firmware, seconds=seconds,
                        on_tx=lambda data, t_us: sent.extend(data), **kwargs)
    return result, sent.decode("latin-1").replace("\r\n", "\n")


def lines(text):
    return text.strip().splitlines()


@pytest.fixture
def dev():
    return runtime.set_device(runtime.Device("4.4"))


# time ---------------------------------------------------------------------------------------
def test_ticks_add_and_diff_wrap_at_2_30(dev):
    top = 2 ** 30 - 2
    assert utime.ticks_add(top, 5) == 3
    assert utime.ticks_diff(3, top) == 5
    assert utime.ticks_diff(top, 3) == -5
    assert utime.ticks_add(0, -1) == 2 ** 30 - 1
    assert utime.ticks_diff(0, 2 ** 29) == -(2 ** 29)


def test_ticks_ms_wraps_after_2_30_ms(dev):
    dev.wait_until((2 ** 30 + 7) * 1000)
    assert utime.ticks_ms() == 7
    assert utime.ticks_us() == ((2 ** 30 + 7) * 1000) & (2 ** 30 - 1)
    assert utime.ticks_cpu() == (dev.now_us() * 400) & (2 ** 30 - 1)   # 400 MHz DWT


def test_sleeps_advance_the_virtual_clock(dev):
    utime.sleep_ms(250)
    assert dev.now_us() == 250_000
    utime.sleep(0.5)
    utime.sleep_us(30)
    assert dev.now_us() == 750_030
    assert utime.time() == 0
    utime.sleep(1)
    assert utime.time() == 1


def test_localtime_counts_from_2000(dev):
    assert utime.localtime(0) == (2000, 1, 1, 0, 0, 0, 5, 1)
    assert utime.localtime(86400 * 60 + 3723) == (2000, 3, 1, 1, 2, 3, 2, 61)
    assert utime.mktime(utime.localtime(123456789)) == 123456789


def test_clock_fps_is_a_cumulative_average_in_whole_ms(dev):
    clock = utime.clock()
    clock.tick()
    utime.sleep_us(900)
    assert clock.fps() == math.inf      # no whole millisecond passed
    clock.reset()
    utime.sleep_us(100)
    for step in (20, 30):
        clock.tick()
        utime.sleep_ms(step)
        fps = clock.fps()
    assert fps == pytest.approx(1000 / 25)
    assert clock.avg() == 25
    clock.reset()
    assert math.isnan(clock.avg())


def test_board_time_in_a_script(tmp_path):
    result, text = run_board(tmp_path, """
        import time, utime
        t0 = time.ticks_ms()
        time.sleep_ms(100)
        print(time.ticks_diff(time.ticks_ms(), t0), utime is time)
        c = time.clock()
        for i in range(4):
            c.tick()
            time.sleep_ms(10)
            f = c.fps()
        print(f)
    """)
    assert result.exit_code == 0, result.error
    assert lines(text) == ["100 True", "100.0"]


# micropython --------------------------------------------------------------------------------
def test_schedule_queue_full_at_eight(tmp_path):
    result, text = run_board(tmp_path, """
        import micropython, time
        ran = []
        def fill(_):
            n = 0
            try:
                for i in range(9):
                    micropython.schedule(ran.append, i)
                    n += 1
            except RuntimeError as e:
                print("full after", n, e)
        micropython.schedule(fill, None)
        time.sleep_ms(1)
        print(ran)
    """)
    assert result.exit_code == 0, result.error
    assert lines(text) == ["full after 8 schedule queue full", "[0, 1, 2, 3, 4, 5, 6, 7]"]


def test_scheduled_callback_runs_between_statements(tmp_path):
    result, text = run_board(tmp_path, """
        import micropython
        seen = []
        micropython.schedule(seen.append, 1)
        x = len(seen)
        print(x, micropython.const(42))
    """)
    assert lines(text) == ["1 42"]


def test_a_callback_delivered_between_statements_is_charged_like_a_direct_call(tmp_path):
    # CPython 3.11 does not trace what sys.call_tracing runs from inside a trace function
    # unless the trace function is set again: a callback delivered at a line event of board
    # code (the usual place) ran its lines uncharged
    result, text = run_board(tmp_path, """
        import micropython, time
        def work(_):
            n = 200
            while n:
                n -= 1
        t0 = time.ticks_us()
        work(0)
        t1 = time.ticks_us()
        micropython.schedule(work, 0)
        x = 1
        t2 = time.ticks_us()
        print(time.ticks_diff(t1, t0), time.ticks_diff(t2, t1))
    """)
    direct, delivered = map(int, lines(text)[0].split())
    assert direct > 50                          # 200 interpreted iterations
    assert abs(delivered - direct) <= 5, (direct, delivered)


def test_a_hard_timer_callback_fired_at_a_line_event_is_charged_like_a_direct_call(tmp_path):
    # the timer fires while board code busy-waits (not in a sleep): from the line tracer, where
    # sys.call_tracing alone ran the callback's lines uncharged
    result, text = run_board(tmp_path, """
        import time
        from pyb import Timer
        def work(t):
            k = 150
            while k:
                k -= 1
        t0 = time.ticks_us()
        work(None)
        direct = time.ticks_diff(time.ticks_us(), t0)
        took = []
        def cb(t):
            a = time.ticks_us()
            work(t)
            took.append(time.ticks_diff(time.ticks_us(), a))
        tim = Timer(2, freq=1000)
        tim.callback(cb)
        while not took:
            pass
        tim.callback(None)
        print(direct, took[0])
    """, firmware="4.6")
    assert result.exit_code == 0, result.error
    direct, in_irq = map(int, lines(text)[0].split())
    assert direct > 40
    assert abs(in_irq - direct) <= 5, (direct, in_irq)


def test_heap_lock_makes_modelled_allocations_fail(tmp_path):
    result, text = run_board(tmp_path, """
        import micropython, audio
        micropython.heap_lock()
        try:
            audio.init()
        except MemoryError as e:
            print(e)
        print(micropython.heap_unlock())
        audio.init()
        print("ok")
    """)
    assert lines(text) == ["memory allocation failed, heap is locked", "0", "ok"]


def test_mem_info_lines_match_gc(tmp_path):
    result, text = run_board(tmp_path, """
        import micropython, gc
        micropython.mem_info()
        print(gc.mem_free(), gc.mem_alloc())
        micropython.alloc_emergency_exception_buf(100)
        micropython.kbd_intr(-1)
        print(micropython.stack_use() > 0)
    """)
    out = lines(text)
    assert out[0].startswith("stack: ") and out[0].endswith(" out of 64512")
    total = runtime.gc_pool_bytes(183 * 1024)
    free, used = map(int, out[3].split())
    assert out[1] == "GC: total: %d, used: %d, free: %d" % (total, used, free)
    assert out[2].startswith(" No. of 1-blocks: ")
    assert out[4] == "True"


def test_mem_info_split_heap_line_in_46(tmp_path):
    result, text = run_board(tmp_path, "import micropython\nmicropython.mem_info()\n",
                             firmware="4.6")
    assert "max new split: " in lines(text)[1]


# gc -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("firmware", list(PROFILES))
def test_gc_mem_free_plus_alloc_is_a_bit_less_than_the_heap(tmp_path, firmware):
    result, text = run_board(tmp_path, """
        import gc, audio
        gc.collect()
        a = gc.mem_free()
        audio.init()
        b = gc.mem_free()
        print(a - b, gc.mem_free() + gc.mem_alloc())
        gc.disable(); print(gc.isenabled()); gc.enable(); print(gc.isenabled())
        print(gc.threshold()); gc.threshold(4096); print(gc.threshold())
    """, firmware=firmware)
    delta, pool = map(int, lines(text)[0].split())
    heap = {"4.4": 183, "4.6": 371, "5.0": 369}[firmware] * 1024   # OMV heap sizes at the tags
    assert delta == 1024
    assert heap - heap // 40 < pool < heap     # ATB/FTB tables take ~2 %
    assert lines(text)[1:] == ["False", "True", "-1", "4096"]


# pyb ----------------------------------------------------------------------------------------
def test_leds(tmp_path):
    result, text = run_board(tmp_path, """
        import pyb
        r, g, b = pyb.LED(1), pyb.LED(2), pyb.LED(3)
        r.on(); g.toggle(); g.toggle(); b.intensity(40)
        print(r.intensity(), g.intensity(), b.intensity())
        pyb.LED(1).off()
        print(r.intensity())
        for n in (0, 4):
            try:
                pyb.LED(n)
            except ValueError as e:
                print(e)
    """)
    assert lines(text) == ["255 0 255", "0", "LED(0) doesn't exist", "LED(4) doesn't exist"]
    log = result.device.state["pyb"]["led_log"]
    assert [entry[1:] for entry in log[:2]] == [(1, 255), (2, 255)]


def test_usb_vcp_recv_restarts_the_timeout_per_byte(tmp_path):
    rx = [(0, b"a"), (80_000, b"b"), (160_000, b"c")]
    result, text = run_board(tmp_path, """
        import pyb, time
        u = pyb.USB_VCP()
        t0 = time.ticks_ms()
        data = u.recv(4, timeout=100)
        print(data, time.ticks_diff(time.ticks_ms(), t0) // 10)
        print(u.any(), u.read(), u.readline())
        print(u.isconnected())
    """, rx=rx)
    # a at 0, b at 80 ms, c at 160 ms, then 100 ms without a byte -> returns short at ~260 ms
    assert lines(text) == ["b'abc' 26", "False None None", "True"]


def test_usb_vcp_stream_methods(tmp_path):
    result, text = run_board(tmp_path, """
        import pyb
        u = pyb.USB_VCP()
        print(u.any())
        buf = bytearray(3)
        print(u.recv(buf, timeout=10), buf)
        print(u.readline(), u.read(2), u.read())
        print(u.send(b"xyz"), u.write(b"12"), u.send(65))
        u.setinterrupt(-1)
        print(u.recv(2, timeout=50))
    """, rx=b"abcline\nrest")
    out = lines(text)
    assert out[0] == "True"
    assert out[1] == "3 bytearray(b'abc')"
    assert out[2] == "b'line\\n' b're' b'st'"
    assert out[3].endswith("3 2 1") and "xyz12A" in out[3]
    assert out[4] == "b''"


def test_uart_ids_and_wire_time(tmp_path):
    result, text = run_board(tmp_path, """
        import pyb, time
        u = pyb.UART("LP1", 19200, timeout_char=200)
        t0 = time.ticks_us()
        u.write(b"0123456789")
        print(time.ticks_diff(time.ticks_us(), t0) // 1000, u.any())
        try:
            pyb.UART(2, 9600)
        except ValueError as e:
            print(e)
        print(pyb.millis() >= 0, pyb.elapsed_millis(pyb.millis()))
    """)
    out = lines(text)
    assert out[0].endswith("5 0")       # 10 bytes * 10 bits / 19200 baud = 5.2 ms
    assert out[1] == "UART(2) doesn't exist"
    assert out[2] == "True 0"


# omv ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("firmware,version", [("4.4", (4, 4, 2)), ("4.6", (4, 6, 20)),
                                              ("5.0", (5, 0, 0))])
def test_omv_identity(tmp_path, firmware, version):
    result, text = run_board(tmp_path, """
        import omv
        print(omv.version_major, omv.version_minor, omv.version_patch, omv.version_string())
        print(omv.arch(), "|", omv.board_type(), "|", len(omv.board_id()),
              int(omv.board_id(), 16) > 0)
        if hasattr(omv, "disable_fb"):
            print(omv.disable_fb()); omv.disable_fb(True); print(omv.disable_fb())
        else:
            print("no disable_fb")
        print(type(omv.version_minor).__name__)
    """, firmware=firmware)
    # omv.disable_fb is gone from py_omv.c@v5.0.0
    fb = ["False", "True"] if version < (5, 0, 0) else ["no disable_fb"]
    assert lines(text) == ["%d %d %d %d.%d.%d" % (version + version),
                           "NICLAV H7 1024 | NICLAV | 24 True"] + fb + ["int"]


# audio --------------------------------------------------------------------------------------
AUDIO_ERRORS = """
    import audio
    def attempt(label, fn):
        try:
            fn()
            print(label, "ok")
        except Exception as e:
            print(label, type(e).__name__, e)
    attempt("positional", lambda: audio.init(1, 16000))
    attempt("channels", lambda: audio.init(channels=2))
    attempt("low", lambda: audio.init(frequency=8000))
    attempt("high", lambda: audio.init(frequency=200000))
    attempt("48k", lambda: audio.init(frequency=48000))
    attempt("samples", lambda: audio.init(samples=256))
    attempt("samples17", lambda: audio.init(samples=17))
    attempt("samples1024", lambda: audio.init(samples=1024))
    attempt("samples0", lambda: audio.init(samples=0))
    attempt("callback", lambda: audio.start_streaming(5))
"""


def test_audio_start_before_init_fails_and_frequency_is_ignored(tmp_path):
    result, text = run_board(tmp_path, """
        import audio, time
        try:
            audio.start_streaming(print)
        except OSError as e:
            print(e)
        n = []
        audio.init(frequency=48000)
        cb = lambda buf: n.append(len(buf))     # kept: 4.4 holds it only in a C static
        audio.start_streaming(cb)
        time.sleep_ms(320)
        print(len(n), n[0])
    """)
    assert lines(text) == ["DFSDM DMA transfer failed!", "10 1024"]   # still 16 kHz


GC_ROOTS = """
    import audio, gc, time
    class Ring:
        def __init__(self):
            self.n = 0
            self.pcm = None
        def callback(self, pcm):
            self.n += 1
            {keep_pcm}
    ring = Ring()
    audio.init(channels=1, frequency=16000, gain_db=0, highpass=0.9883)
    {start}
    {collect_before}
    time.sleep_ms(100)
    gc.collect()
    time.sleep_ms(100)
    print(ring.n)
"""


@pytest.mark.parametrize("firmware", list(PROFILES))
@pytest.mark.parametrize("case, faults_on_44", [
    ("temporary bound method", True),
    ("kept bound method, PCM dropped", True),
    ("kept method, collect before the first block", True),
    ("kept method and PCM", False),
])
def test_objects_held_only_by_c_statics_die_on_4_4(tmp_path, firmware, case, faults_on_44):
    # py_audio.c@v4.4.2 keeps g_audio_callback and g_pcmbuf in C statics the GC does not scan
    # (ports/stm32/gccollect.c); from v4.5.6 they are root pointers (6373e0d70)
    keep = case != "temporary bound method"
    code = GC_ROOTS.format(
        keep_pcm="self.pcm = pcm" if case != "kept bound method, PCM dropped" else "pass",
        start=("cb = ring.callback\n    audio.start_streaming(cb)" if keep
               else "audio.start_streaming(ring.callback)"),
        collect_before="gc.collect()" if case.endswith("first block") else "")
    result, text = run_board(tmp_path, code, firmware=firmware)
    if firmware == "4.4" and faults_on_44:
        assert result.exit_code == 3
        static = "g_audio_callback" if case == "temporary bound method" else "g_pcmbuf"
        assert result.error.startswith("HardFault: ") and static in result.error
    else:
        assert result.exit_code == 0, result.error
        assert int(lines(text)[-1]) >= 5


@pytest.mark.parametrize("firmware", list(PROFILES))
def test_zero_channels_pass_init_and_the_dma_task_then_corrupts_memory(tmp_path, firmware):
    # the check is g_channels != 1 && g_channels > AUDIO_MAX_CHANNELS (py_audio.c@v4.4.2 l.140):
    # 0 passes, the buffer is m_new(int16_t, 512 * 0) and the task writes 512 samples into it
    result, text = run_board(tmp_path, """
        import audio, time
        audio.init(channels=0)
        print("init ok")
        cb = lambda buf: None
        audio.start_streaming(cb)
        time.sleep_ms(100)
    """, firmware=firmware)
    assert lines(text)[0] == "init ok"
    assert result.exit_code == 3 and "channels=0" in result.error


def test_audio_init_errors_4_4(tmp_path):
    result, text = run_board(tmp_path, AUDIO_ERRORS, firmware="4.4")
    out = dict(line.split(" ", 1) for line in lines(text))
    assert out["positional"] == "ok"
    assert out["channels"] == "OSError Invalid number of channels!"
    assert out["low"] == out["high"] == "OSError Invalid frequency!"
    assert out["48k"] == "ok"
    assert out["samples"].startswith("TypeError")
    assert out["callback"] == "OSError Invalid callback object!"


def test_audio_init_errors_4_6(tmp_path):
    result, text = run_board(tmp_path, AUDIO_ERRORS, firmware="4.6")
    out = dict(line.split(" ", 1) for line in lines(text))
    assert out["positional"].startswith("TypeError")
    assert out["channels"] == "OSError Invalid number of channels!"
    assert out["samples"] == "ok"
    assert out["samples17"].startswith("ValueError Invalid number of samples")
    assert out["samples1024"] == ("ValueError Invalid number of samples.The number of samples "
                                  "must be a multiple of 16,and a maximum of 512")
    assert out["samples0"] == "ok"          # 0 or less selects the default 512
    assert out["callback"] == "OSError Invalid callback object!"


def write_wav(path, samples, rate=16000, channels=1, width=2):
    with wave.open(str(path), "wb") as wav:
        wav.setnchannels(channels)
        wav.setsampwidth(width)
        wav.setframerate(rate)
        wav.writeframes(np.asarray(samples, dtype="<i2").tobytes())


STREAM = """
    import audio, time, ustruct
    bufs = []
    firsts = []
    def cb(buf):
        if not bufs or bufs[0] is not buf:
            bufs.append(buf)
        firsts.append(ustruct.unpack_from("<h", buf, 0)[0])
    audio.init(gain_db=0) if {kw} else audio.init()
    audio.start_streaming(cb)
    time.sleep_ms(1000)
    audio.stop_streaming()
    time.sleep_ms(200)
    print(len(bufs), len(bufs[0]), type(bufs[0]).__name__, len(firsts))
    print(firsts[:3])
"""


@pytest.mark.parametrize("firmware", list(PROFILES))
def test_audio_callbacks_get_the_same_bytearray_every_32ms(tmp_path, firmware):
    ramp = np.arange(16000 * 2) % 20000
    write_wav(tmp_path / "ramp.wav", ramp)
    result, text = run_board(tmp_path, STREAM.format(kw=firmware != "4.4"), firmware=firmware,
                             stimulus="wav:%s" % (tmp_path / "ramp.wav"))
    assert result.exit_code == 0, result.error
    # 1000 ms / 32 ms = 31 blocks, none after stop_streaming
    assert lines(text) == ["1 1024 bytearray 31", "[0, 512, 1024]"]
    assert result.summary["callbacks_delivered"] == 31
    assert result.summary["callbacks_dropped"] == 0


def test_audio_gain_is_applied_from_4_6_only(tmp_path):
    write_wav(tmp_path / "tone.wav", np.full(16000, 1000))
    code = STREAM.format(kw=False)
    spec = "wav:%s" % (tmp_path / "tone.wav")
    _, text44 = run_board(tmp_path, code, firmware="4.4", stimulus=spec)
    _, text46 = run_board(tmp_path, code, firmware="4.6", stimulus=spec)
    assert lines(text44)[1] == "[1000, 1000, 1000]"
    assert lines(text46)[1] == "[15875, 15875, 15875]"   # 24 dB, 3 fractional bits: 127/8


def test_audio_blocks_drop_while_the_main_loop_hogs(tmp_path):
    result, text = run_board(tmp_path, """
        import audio, time, pyb
        n = [0]
        def cb(buf):
            n[0] += 1
        audio.init()
        audio.start_streaming(cb)
        pyb.udelay(330_000)       # one long C call: no statement boundary for 330 ms
        time.sleep_ms(100)
        audio.stop_streaming()
        print(n[0])
    """)
    # blocks at 32..320 ms complete during the call: the first is pending, 9 are dropped
    assert result.summary["callbacks_dropped"] == 9
    assert lines(text) == [str(result.summary["callbacks_delivered"])]
    assert result.summary["callbacks_delivered"] == 1 + 3


def test_audio_callback_time_is_measured(tmp_path):
    result, _ = run_board(tmp_path, """
        import audio, time
        def cb(buf):
            s = 0
            for i in range(100):
                s += i
        audio.init()
        audio.start_streaming(cb)
        time.sleep_ms(330)
    """)
    assert result.summary["callbacks_delivered"] == 10
    # 100 iterations of the for line (FOR_ITER, store) and the body (2 loads, +=, store, the
    # jump back), a few lines around them, plus the 512-sample conversion
    cost = runtime.CostModel("4.4")
    c = cost.class_us
    per_iter = c["iter"] + 4 * c["load"] + c["binop"] + c["branch"]
    expected_ms = (100 * per_iter + 512 * cost.sample_us) / 1e3
    got = result.summary["device_ms_per_callback"]
    assert expected_ms <= got <= expected_ms + 0.004


def test_audio_samples_kwarg_sets_the_block_size_in_4_6(tmp_path):
    result, text = run_board(tmp_path, """
        import audio, time
        sizes = []
        audio.init(samples=256)
        audio.start_streaming(lambda buf: sizes.append(len(buf)))
        time.sleep_ms(160)
        print(len(sizes), sizes[0])
    """, firmware="4.6")
    assert lines(text) == ["10 512"]       # 256 samples = 16 ms per block


def test_a_scheduled_callback_exception_is_printed_and_swallowed(tmp_path):
    # mp_sched_run_pending runs micropython.schedule callbacks through
    # mp_call_function_1_protected (py/scheduler.c@v1.19.1): the traceback goes to stdout (the
    # USB stream) and the interrupted code goes on; a later schedule still runs.
    result, text = run_board(tmp_path, """
        import micropython, time
        def bad(_):
            raise ValueError("from callback")
        def good(_):
            print("good ran")
        try:
            micropython.schedule(bad, 0)
            x = 1
            print("reached")
        except ValueError as e:
            print("caught", e)
        micropython.schedule(good, 0)
        time.sleep_ms(1)
    """)
    assert result.exit_code == 0, result.error
    assert lines(text) == ["Traceback (most recent call last):", '  File "main.py", line 4, in bad',
                           "ValueError: from callback", "reached", "good ran"]


@pytest.mark.parametrize("firmware", list(PROFILES))
def test_an_audio_callback_exception_locks_the_scheduler_for_good(tmp_path, firmware):
    # The audio callback runs from a static sched node, unprotected: the exception reaches the
    # interrupted code and mp_sched_unlock is never reached, so nothing scheduled runs again.
    result, text = run_board(tmp_path, """
        import audio, micropython, time
        calls = []
        def cb(buf):
            calls.append(1)
            raise ValueError("in audio callback")
        audio.init(channels=1, frequency=16000, gain_db=0, highpass=0.9883)
        audio.start_streaming(cb)
        try:
            time.sleep_ms(100)
        except ValueError as e:
            print("caught", e)
        micropython.schedule(print, "never printed")
        time.sleep_ms(500)
        print(len(calls))
    """, firmware=firmware)
    assert result.exit_code == 0, result.error
    assert lines(text) == ["caught in audio callback", "1"]
    assert result.summary["callbacks_dropped"] >= 12      # ~500 ms of blocks, never delivered


def test_realtime_paces_device_time_to_the_wall_clock(tmp_path):
    import time as host_time
    start = host_time.perf_counter()
    result, _ = run_board(tmp_path, "import time\nwhile True:\n    time.sleep_ms(10)\n",
                          seconds=0.3, realtime=True)
    assert result.exit_code == 0
    assert host_time.perf_counter() - start >= 0.3


SNAPSHOT_DELIVERY = """
    import audio, sensor, time
    sensor.reset()
    sensor.set_pixformat(sensor.GRAYSCALE)
    sensor.set_framesize(sensor.HQVGA)
    got = []
    def cb(buf):
        got.append(time.ticks_us())
    audio.init(channels=1, frequency=16000, gain_db=0, highpass=0.9883)
    audio.start_streaming(cb)
    inside = 0
    for i in range(60):
        n = len(got)
        sensor.snapshot()
        t = time.ticks_us()
        if len(got) > n and got[-1] < t - 200:
            inside += 1         # a callback ran while snapshot waited
    print(len(got), inside)
"""


@pytest.mark.parametrize("firmware, runs_inside", [("4.4", False), ("4.6", False), ("5.0", True)])
def test_scheduled_callbacks_run_inside_snapshot_only_from_4_8(tmp_path, firmware, runs_inside):
    # sensor.c@v4.4.2 / omv_csi.c@v4.6.20 wait with a bare __WFI(); from v4.8.0 (7f20081d9)
    # the wait calls mp_event_handle_nowait(), which runs pending callbacks
    result, text = run_board(tmp_path, SNAPSHOT_DELIVERY, firmware=firmware)
    assert result.exit_code == 0, result.error
    blocks, inside = map(int, lines(text)[-1].split())
    assert blocks >= 40
    assert (inside > 10) == runs_inside and (inside == 0) == (not runs_inside)


def test_no_scheduled_callback_runs_inside_a_c_call():
    # work a shim charges is C code: the DMA interrupt fires (its timer runs) but the callback
    # it schedules waits for the next pending check at a board statement
    dev = runtime.Device("4.4")
    ran, fired = [], []
    dev.add_timer(50, lambda d: (fired.append(d.now_us()), d.schedule(ran.append, 1, node=True)))
    dev.charge(500.0)
    assert len(fired) == 1 and ran == []     # fired (at the end of the charged work)
    dev.poll()
    assert ran == [1]

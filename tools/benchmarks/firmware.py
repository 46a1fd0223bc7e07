"""Firmware timing on the emulator's cost model: per-frame device time, plain and with an impact.

For every camera frame interval (snapshot return to the next snapshot return) the device's
busy time is the interval minus the time the emulated device sat idle waiting (``idle_us``).
Intervals are classed by what ran in them, first match: ``impact`` (MFCC frames / the
terrain model, wherever they ran), ``collect`` (the idle-time ``gc.collect()``, once a
second, which must end before the next frame is due), ``status`` (the once-a-second status),
``plain`` (force and audio only). Target: at most half the 23.3 ms frame period for every
impact frame, 1.2 ms mean for plain ones. Then the board's MFCC of one window and detector
block directly, and a 10-minute virtual walk: frames dropped, audio blocks dropped, impacts,
latency (impact onset -> terrain message), heap. Every figure is printed for profiles 4.4,
4.6 and 5.0 under both cost sets (``central``, ``pessimistic``:
``host_emulator/costs/<profile>.json``, docs/device_time.md); they are estimates from the
cost model, not measurements on a board.
"""
import os
import sys
import tempfile
import time

import numpy as np

from host_emulator import boardlib, runtime, stimulus
from tools import emulate

FRAME_US = 1e6 / 43


PROFILES = ("4.4", "4.6", "5.0")
CLASSES = ("impact", "collect", "status", "plain")     # an interval's class: first that ran


def frame_costs(profile, seconds, costs="central", seed=11, models=None, marked=(),
                setup=None):
    """(busy device us of each frame interval, its class, staging notes, frames dropped,
    audio callbacks dropped). ``models``: the folder whose sidecars ``emulate.stage`` takes
    (default ``models/``); ``marked``: more classes, (name, module, class, method): an
    interval in which that method ran is of that class (after the others, before ``plain``);
    ``setup(board)`` runs before ``main.py``."""
    classes = CLASSES[:-1] + tuple(m[0] for m in marked) + CLASSES[-1:]
    with tempfile.TemporaryDirectory(prefix="paw-bench-") as tmp:
        flash, notes = emulate.stage(tmp, models=models or emulate.MODELS)
        dev = runtime.Device(profile, stimulus=stimulus.parse("virtual:walk,seed=%d" % seed),
                             seconds=seconds, costs=costs)
        runtime.set_device(dev)
        board = boardlib.Board(flash, dev)
        board.sys.path.append(boardlib.MAIN_SYS_PATH)     # as board/main.py does
        marks = {name: [] for name in classes[:-1]}

        def mark(kind, fn):
            def wrapped(*args, **kwargs):
                marks[kind].append(dev.now_us())
                return fn(*args, **kwargs)
            return wrapped

        mfcc = board.module("mfcc")
        mfcc.MFCC.add_frame = mark("impact", mfcc.MFCC.add_frame)
        status, idle = board.module("status"), board.module("idle")
        status.Status.report = mark("status", status.Status.report)
        idle.Idle.collect = mark("collect", idle.Idle.collect)
        for name, module, cls, method in marked:
            c = getattr(board.module(module), cls)
            setattr(c, method, mark(name, getattr(c, method)))
        if setup is not None:
            setup(board)
        frames = []
        hook = dev.on_frame

        def on_frame(index, t_us, frame_us=FRAME_US):
            frames.append((dev.now_us(), dev.stats["idle_us"]))
            return hook(index, t_us, frame_us)

        dev.on_frame = on_frame
        try:
            board.run(os.path.join(flash, "main.py"))
        except runtime.TimeLimit:
            pass
    t = np.array([f[0] for f in frames], dtype=np.float64)
    idle = np.array([f[1] for f in frames])
    busy = np.diff(t) - np.diff(idle)
    kind = np.array(["plain"] * len(busy), dtype=object)
    for name in reversed(classes[:-1]):         # the first class in classes wins
        if marks[name]:
            k = np.searchsorted(t, np.array(marks[name], dtype=np.float64)) - 1
            k = k[(k >= 0) & (k < len(busy))]
            kind[k] = name
    return (busy[5:], kind[5:], notes, dev.stats["frames_dropped"],
            dev.stats["callbacks_dropped"])


def _costs(profile, costs):
    c = runtime.CostModel(profile, costs)
    cpi = c.data["cpi"].get(costs, {})
    return ("%s %s: %.0f MHz, CPI interpreter %s / ulab loops %s; a 512-element ulab product "
            "%.0f us, fft 512 %.0f us, gc.collect of 32 kB live %.2f ms; TFLM fitted to "
            "Table I (%.1f us + %.4f us/MAC)"
            % (profile, costs, c.data["cpu_hz"] / 1e6, cpi.get("interp"), cpi.get("kernel"),
               c.ulab(512), c.fft(512), c.gc_collect(32 * 1024) / 1e3, c.tflm_invoke_us,
               c.tflm_mac_us))


def board_calls(profile, costs):
    """Device ms of the board's MFCC of one window and detector blocks (quiet, impact)."""
    from host_emulator.openmv.ulab import numpy as unp
    dev = runtime.Device(profile, costs=costs)
    flash = os.path.join(emulate.REPO, "board")
    board = boardlib.board(flash, dev)
    runtime.set_device(dev)
    mfcc, detector = board.module("mfcc"), board.module("detector")
    rng = np.random.default_rng(5)
    x = unp.array(np.clip(rng.normal(0, 3000, 1000), -32768, 32767).astype(np.int16).tolist(),
                  dtype=unp.int16)
    quiet = unp.array(rng.normal(0, 30, 512).astype(np.int16).tolist(), dtype=unp.int16)
    loud = unp.array((np.where(np.arange(512) % 2, 8000, -8000) * (np.arange(512) >= 256))
                     .astype(np.int16).tolist(), dtype=unp.int16)
    out = {}
    with boardlib.accounting(dev, board):
        m = mfcc.MFCC()
        t0 = dev.now_us()
        for f in range(m.n_frames):
            m.add_frame(x[f * m.hop:f * m.hop + m.n_fft])
        m.coefficients()
        out["mfcc_window_ms"] = (dev.now_us() - t0) / 1e3
        det = detector.Detector()
        det.process(quiet, 0)
        t0 = dev.now_us()
        for k in range(1, 11):
            det.process(quiet, 512 * k)
        out["detector_quiet_ms"] = (dev.now_us() - t0) / 1e4
        t0 = dev.now_us()
        det.process(loud, 512 * 11)
        out["detector_impact_ms"] = (dev.now_us() - t0) / 1e3
    return out


def main(minutes=10.0):
    print("target: busy time per frame <= %.1f ms (half the %.1f ms frame period)"
          % (FRAME_US / 2e3, FRAME_US / 1e3))
    for profile in PROFILES:
        for costs in runtime.COST_SETS:
            print("\ncost model: " + _costs(profile, costs))
            b = board_calls(profile, costs)
            print("  board MFCC of a window %.2f ms; detector block quiet %.3f ms, with an "
                  "impact %.3f ms" % (b["mfcc_window_ms"], b["detector_quiet_ms"],
                                      b["detector_impact_ms"]))
            busy, kind, notes, dropped, audio = frame_costs(profile, 20, costs)
            print("  20 device-s of virtual walk (%s)" % "; ".join(notes))
            for name in CLASSES:
                sel = busy[kind == name]
                if len(sel):
                    print("  %-7s frames %5d  busy mean %6.3f ms  max %6.3f ms  (%.0f%% of "
                          "period)" % (name, len(sel), sel.mean() / 1e3, sel.max() / 1e3,
                                       100 * sel.max() / FRAME_US))
            print("  frames dropped %d, audio callbacks dropped %d" % (dropped, audio))
    for profile in PROFILES:
        for costs in runtime.COST_SETS:
            _walk(profile, costs, minutes)


def _walk(profile, costs, minutes):
    """The long walk: drops, impacts, latency, load and heap."""
    wall = time.perf_counter()
    result, rec, _ = emulate.run(profile, seconds=60 * minutes,
                                 stimulus="virtual:walk,seed=12", costs=costs)
    fig = emulate.score(result, rec)
    heap = [m.heap_free for m in rec.of("status")[3:]]
    print("\nprofile %s, %s costs, %g-minute virtual walk (%.0f s on this host)"
          % (profile, costs, minutes, time.perf_counter() - wall))
    print("  frames captured %d, dropped %d (status: %d); audio callbacks dropped %d, "
          "audio blocks dropped (status) %d"
          % (fig["frames_captured"], fig["frames_dropped"],
             fig["status_last"]["frames_dropped"], fig["audio_callbacks_dropped"],
             fig["status_last"]["audio_dropped"]))
    print("  impacts true %d, detected %d, missed %d, false %d; latency mean %s ms, max %s ms"
          % (fig["impacts_true"], fig["impacts_detected"], fig["impacts_missed"],
             fig["impacts_false"], fig.get("latency_ms_mean"), fig.get("latency_ms_max")))
    lat = latencies(fig)
    if len(lat):
        own = lat[:, 1] - lat[:, 2]
        print("  from the detector's onset (the firmware's part): mean %.1f ms, max %.1f ms"
              % (own.mean(), own.max()))
        worst = np.argsort(-lat[:, 1])[:3]
        print("  latency p99 %.1f ms; slowest: %s" % (np.percentile(lat[:, 1], 99), ", ".join(
            "%.1f ms at %.1f s (onset found %.1f ms late)" % (lat[i, 1], lat[i, 0] / 1e6,
                                                                lat[i, 2]) for i in worst)))
    print("  MCU load %.1f %%; heap peak %d B; heap free min %d max %d B; loop errors %d"
          % (100 * fig["mcu_load"], fig["heap_peak_bytes"], min(heap), max(heap),
             fig["status_last"]["loop_errors"]))


def latencies(fig):
    """Rows (true onset us, impact -> message ms, detector onset - true onset ms) of a
    scored run's matched impacts."""
    _, matched = fig["terrain_series"]
    return np.array([(t, (m.t_device_us - t) / 1e3, (m.impact_t_us - t) / 1e3)
                     for t, _, m in matched]).reshape(-1, 3)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)

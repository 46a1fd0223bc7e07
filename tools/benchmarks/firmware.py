"""Firmware timing on the emulator's cost model: per-frame device time, plain and with an impact.

For every camera frame interval (snapshot return to the next snapshot return) the device's
busy time is the interval minus the time the emulated device sat idle waiting (``idle_us``).
Intervals are classed by what ran in them: ``plain`` (force only), ``impact`` (also MFCC
frames / the terrain model, wherever they ran: in the loop or in the scheduled wake during
the camera wait), ``status`` (the once-a-second status with ``gc.collect``). Target: at most
half the 23.3 ms frame period. Then a 10-minute virtual walk per profile: frames dropped,
impacts, latency, heap. Figures are estimates from ``host_emulator.runtime.CostModel`` (its
assumptions are printed), not measurements on a board.
"""
import os
import sys
import tempfile
import time

import numpy as np

from host_emulator import boardlib, runtime, stimulus
from tools import emulate

FRAME_US = 1e6 / 43


def _frame_costs(profile, seconds):
    """Busy device time (us) of each frame interval, with the interval's class."""
    with tempfile.TemporaryDirectory(prefix="paw-bench-") as tmp:
        flash, notes = emulate.stage(tmp)
        dev = runtime.Device(profile, stimulus=stimulus.parse("virtual:walk,seed=11"),
                             seconds=seconds)
        runtime.set_device(dev)
        board = boardlib.Board(flash, dev)
        marks = {"impact": [], "status": []}

        def mark(kind, fn):
            def wrapped(*args, **kwargs):
                marks[kind].append(dev.now_us())
                return fn(*args, **kwargs)
            return wrapped

        mfcc = board.module("mfcc")
        mfcc.MFCC.add_frame = mark("impact", mfcc.MFCC.add_frame)
        app = board.module("app")
        app.App.status = mark("status", app.App.status)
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
    for name in ("impact", "status"):
        if marks[name]:
            k = np.searchsorted(t, np.array(marks[name], dtype=np.float64)) - 1
            k = k[(k >= 0) & (k < len(busy))]
            kind[k] = name
    return busy[5:], kind[5:], notes, dev.stats["frames_dropped"]


def _costs():
    c = runtime.CostModel()
    names = ("line_us", "call_us", "ulab_elem_us", "fft_point_us", "tflm_mac_us",
             "tflm_invoke_us", "image_pixel_us", "byte_copy_us", "usb_byte_us", "sample_us")
    return ", ".join("%s=%s" % (n, getattr(c, n)) for n in names if hasattr(c, n))


def main(minutes=10.0):
    print("cost model (host_emulator.runtime.CostModel): " + _costs())
    print("target: busy time per frame <= %.1f ms (half the %.1f ms frame period)"
          % (FRAME_US / 2e3, FRAME_US / 1e3))
    for profile in ("4.4", "4.6"):
        busy, kind, notes, dropped = _frame_costs(profile, 20)
        print("\nprofile %s, 20 device-s of virtual walk (%s)" % (profile, "; ".join(notes)))
        for name in ("plain", "impact", "status"):
            sel = busy[kind == name]
            if len(sel):
                print("  %-7s frames %5d  busy mean %6.3f ms  max %6.3f ms  (%.0f%% of period)"
                      % (name, len(sel), sel.mean() / 1e3, sel.max() / 1e3,
                         100 * sel.max() / FRAME_US))
        print("  frames dropped %d" % dropped)
    for profile in ("4.4", "4.6"):
        wall = time.perf_counter()
        result, rec, _ = emulate.run(profile, seconds=60 * minutes,
                                     stimulus="virtual:walk,seed=12")
        fig = emulate.score(result, rec)
        heap = [m.heap_free for m in rec.of("status")[3:]]
        print("\nprofile %s, %g-minute virtual walk (%.0f s on this host)"
              % (profile, minutes, time.perf_counter() - wall))
        print("  frames captured %d, dropped %d (status: %d); audio callbacks dropped %d"
              % (fig["frames_captured"], fig["frames_dropped"],
                 fig["status_last"]["frames_dropped"], fig["audio_callbacks_dropped"]))
        print("  impacts true %d, detected %d, missed %d, false %d; latency mean %s ms, max %s ms"
              % (fig["impacts_true"], fig["impacts_detected"], fig["impacts_missed"],
                 fig["impacts_false"], fig.get("latency_ms_mean"), fig.get("latency_ms_max")))
        print("  MCU load %.1f %%; heap peak %d B; heap free min %d max %d B; loop errors %d"
              % (100 * fig["mcu_load"], fig["heap_peak_bytes"], min(heap), max(heap),
                 fig["status_last"]["loop_errors"]))


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)

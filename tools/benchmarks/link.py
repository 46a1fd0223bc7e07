"""Link protocol figures: bytes per message, link load at 43 FPS, encode and decode rates.

- Wire size of every message type (docs/protocol.md), and the stream's load at 43 force
  messages/s + one status/s + two terrain/s (a brisk walk), as a share of USB full speed
  (CDC bulk: 19 x 64-byte packets per 1 ms frame, 1.216 MB/s at best) and of UARTs.
- Device time per message: board/lib/link.py running on the emulated device (its cost model
  charges interpreted lines and the USB copy), so an estimate of the Cortex-M7 time.
- Host encode rate: the same Link under CPython (boardlib); host decode rate: the streaming
  decoder over a recorded stream.
"""
import os
import tempfile
import time

from host_emulator import boardlib, runner, runtime
from tools.pawlink.decoder import Decoder
from tools.pawlink.protocol import BOARD_DIR

N_DEVICE = 2000
DEVICE_SCRIPT = """
import pyb, link
l = link.Link(pyb.USB_VCP())
probs = [0.1, 0.1, 0.5, 0.1, 0.1, 0.1]
for i in range({n}):
    l.{call}
"""
CALLS = {
    "force": "force(i * 23256, 1.0, -2.0, 15.0)",
    "terrain": "terrain(i * 23256, i * 23256 - 40000, 2, probs)",
    "status": "status(i * 23256, fps=43.0, frames=i, heap_free=120000, faults=8, "
              "fault_text='camera: timeout')",
}


class _Sink:
    def __init__(self):
        self.data = bytearray()

    def write(self, buf):
        self.data += bytes(buf)
        return len(buf)


def _sizes():
    sink = _Sink()
    link = boardlib.load("link", flash=BOARD_DIR, device=runtime.Device()).Link(sink)
    sizes = {}
    for name, send in (
            ("force", lambda: link.force(0, 1.0, 2.0, 3.0)),
            ("terrain (6 classes)", lambda: link.terrain(0, 0, 1, [1 / 6] * 6)),
            ("status (15-char fault text)", lambda: link.status(0, fault_text="camera: timeout")),
            ("hello (2 sha256 hashes)", lambda: link.hello(0, "1.0.0", "4.4",
                                                           {"force": "ab" * 32,
                                                            "terrain": "cd" * 32})),
            ("frame 240x160 (10 chunks)", lambda: link.frame(0, 0, 240, 160, bytes(38400))),
            ("audio clip 1000 samples", lambda: link.audio_clip(0, 0, bytes(2000)))):
        before = len(sink.data)
        send()
        sizes[name] = len(sink.data) - before
    return sizes, link, sink


def _device_us(call):
    with tempfile.TemporaryDirectory() as flash:
        lib = os.path.join(flash, "lib")
        os.makedirs(lib)
        for name in ("link.py", "protocol.py"):
            with open(os.path.join(BOARD_DIR, "lib", name)) as src, \
                    open(os.path.join(lib, name), "w") as dst:
                dst.write(src.read())
        script = os.path.join(flash, "main.py")
        base = os.path.join(flash, "base.py")
        for path, n in ((script, N_DEVICE), (base, 1)):
            with open(path, "w") as fh:
                fh.write(DEVICE_SCRIPT.format(n=n, call=CALLS[call]))
        full = runner.run(script, flash=flash).summary["device_s"]
        empty = runner.run(base, flash=flash).summary["device_s"]
    return (full - empty) * 1e6 / (N_DEVICE - 1)


def main():
    sizes, link, sink = _sizes()
    print("bytes on the wire per message (16 bytes of framing each):")
    for name, size in sizes.items():
        print("  %-30s %6d B" % (name, size))
    force, status, terrain = (sizes["force"], sizes["status (15-char fault text)"],
                              sizes["terrain (6 classes)"])
    load = 43 * force + status + 2 * terrain
    print("stream at 43 FPS + 1 status/s + 2 terrain/s: %d B/s" % load)
    for name, rate in (("USB full speed CDC (1.216 MB/s)", 1_216_000),
                       ("UART 921600 baud", 92_160), ("UART 115200 baud", 11_520)):
        print("  %-32s %6.2f %% busy" % (name, 100.0 * load / rate))

    print("estimated device time per message (emulated Cortex-M7 cost model):")
    for call in CALLS:
        print("  %-8s %7.1f us" % (call, _device_us(call)))

    n = 20_000
    sink.data.clear()
    t0 = time.perf_counter()
    for i in range(n):
        link.force(i * 23256, 1.0, -2.0, 15.0)
    dt = time.perf_counter() - t0
    print("host encode (board Link under CPython): %.0f force messages/s" % (n / dt))
    stream = bytes(sink.data)
    dec = Decoder()
    t0 = time.perf_counter()
    msgs = [m for i in range(0, len(stream), 4096) for m in dec.feed(stream[i:i + 4096])]
    dt = time.perf_counter() - t0
    print("host decode: %.0f messages/s, %.2f MB/s (%d messages, %d CRC errors)"
          % (len(msgs) / dt, len(stream) / dt / 1e6, len(msgs), dec.stats.crc_errors))
    print("  = %.0fx the 43 FPS stream" % (len(msgs) / dt / 43))


if __name__ == "__main__":
    main()

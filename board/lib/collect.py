"""Collection mode: stream what the data-collection rig records (issue 7, item 1).

Chosen by ``"mode": "collect"`` in ``/config.json`` (docs/configuration.md):

- every camera frame as a FRAME message: 8-bit grayscale, raw and lossless, the device
  timestamp of its capture in the header. ``"collect": {"frame": "full"}`` sends 240x160
  (38,400 B, 10 chunks, 38,640 B on the wire); ``"half"`` shrinks it in place by nearest
  neighbour to 120x80 (9,600 B). USB full speed CDC moves about 1 MB/s in practice, so full
  frames sustain about 25 FPS and the loop then takes the newest frame (the others count as
  dropped); half frames keep up with the camera's 43 FPS (415 kB/s). See docs/firmware.md.
- audio: ``"audio": "request"`` (default) answers each REQ_AUDIO_CLIP with the newest
  ``clip_samples`` samples of the ring (480 ms), ``"stream"`` sends every block as it arrives
  (gapless, 32 kB/s; blocks of ``ring.block`` samples, 512 in this mode on every release:
  ``app.App``); either way with the time of the first sample.

The collector is the app's mode in this mode (the interface of ``app.RunMode``): ``frame``
for every camera frame, ``listen`` for each pass's audio work (``work``, the microphone's,
then the stream), ``clip`` for REQ_AUDIO_CLIP, and no idle step (``idles``).

    col = Collector(link, ring, frame="half", audio="stream", work=mic.work)
    col.frame(t_us, index, img)
    col.listen()
"""
import time

import force

HALF = (120, 80)


class Collector:
    idles = False

    def __init__(self, link, ring, frame="full", audio="request", work=None):
        self.link = link
        self.work = work
        self.ring = ring
        self.half = frame == "half"
        self.stream = audio == "stream"
        self.clip_samples = ring.size - ring.block  # the newest blocks, not the one being filled
        self._clip = bytearray(2 * self.clip_samples)
        self.sent_blocks = 0
        self.clips = 0

    def frame(self, t_us, index, img):
        if self.half:
            img = force.shrink(img, HALF[0], HALF[1])
        self.link.frame(t_us, index, img.width(), img.height(), img.bytearray())

    def listen(self):
        """The pass's audio work, then the blocks that arrived (stream mode)."""
        self.work()
        self.audio(time.ticks_us())

    def audio(self, t_us):
        """Stream mode: send the blocks that arrived since the last call."""
        ring = self.ring
        if not self.stream:
            return
        if ring.written - self.sent_blocks >= ring.blocks:
            self.sent_blocks = ring.written - 1
        while self.sent_blocks < ring.written:
            n = self.sent_blocks
            self.link.audio_clip(t_us, ring.time_of(n * ring.block), ring.block_bytes(n))
            self.sent_blocks += 1

    def clip(self, t_us):
        """Answer REQ_AUDIO_CLIP with the newest ``clip_samples`` samples."""
        ring = self.ring
        first = max(0, ring.count - self.clip_samples)
        n = ring.count - first
        ring.copy_bytes(first, n, self._clip)
        self.link.audio_clip(t_us, ring.time_of(first), memoryview(self._clip)[:2 * n])
        self.clips += 1

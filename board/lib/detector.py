"""Footstep impact detector on the microphone stream.

Each 512-sample block is cut into chunks of 32 samples (2 ms); a chunk's level is its RMS.
The noise floor follows the quiet chunks with an exponential average (time constant
``floor_ms``). A chunk whose level exceeds both ``ratio`` x floor and ``min_level`` triggers;
the onset is the first sample of that chunk whose magnitude exceeds the threshold (else the
chunk's first sample). After a trigger nothing triggers and the floor stays put for
``refractory_ms``, so one footstep gives one onset and its tail does not raise the floor.
The caller starts its window ``pre_trigger`` samples before the onset. The same code
segments recorded clips on the host (through ``host_emulator.boardlib``).

    det = Detector(ratio=3.0, min_level=100, refractory_ms=300, floor_ms=500)
    onset = det.process(block, first_sample)    # sample index, or -1
"""
import math

from micropython import const
from ulab import numpy as np

CHUNK = const(32)
RATE = const(16000)


class Detector:
    def __init__(self, ratio=3.0, min_level=100, refractory_ms=300, floor_ms=500):
        self.ratio = ratio
        self.min_level = min_level
        self.refractory = refractory_ms * RATE // 1000
        self.alpha = min(1.0, CHUNK * 1000 / (floor_ms * RATE))
        self.floor = -1.0
        self.quiet_until = 0
        self.onsets = 0

    def threshold(self):
        return max(self.ratio * self.floor, self.min_level)

    def levels(self, block):
        """RMS of each 32-sample chunk of ``block`` (int16 ndarray), chunk by chunk: the
        float temporaries are 128 bytes, not two copies of the whole block."""
        n = len(block) // CHUNK
        out = np.zeros(n)
        for c in range(n):
            x = np.array(block[c * CHUNK:(c + 1) * CHUNK], dtype=np.float)
            out[c] = math.sqrt(np.mean(x * x))
        return out

    def process(self, block, first):
        """Scan one block (int16 ndarray, length a multiple of 32) whose first sample is number
        ``first``; return the onset sample index of a new impact, or -1."""
        levels = self.levels(block)
        if self.floor < 0:
            self.floor = float(np.median(levels))
        for c in range(len(levels)):
            start = first + c * CHUNK
            if start < self.quiet_until:
                continue
            level = levels[c]
            thr = self.threshold()
            if level <= thr:
                self.floor += self.alpha * (level - self.floor)
                continue
            j = 0
            while j < CHUNK and abs(int(block[c * CHUNK + j])) <= thr:
                j += 1
            onset = start + (j if j < CHUNK else 0)
            self.quiet_until = onset + self.refractory
            self.onsets += 1
            return onset
        return -1

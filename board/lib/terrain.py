"""Terrain label for each footstep: detector onset -> incremental MFCC -> model.

Work is split so that no camera frame is missed: after an onset, each ``n_fft`` frame of the
window is handed to the MFCC as soon as its samples are in the ring (all that are ready, or at
most ``frames_per_step`` per call when given). The MFCC windows the first frame of a pair at
once and transforms the pair when the second arrives (one FFT for two frames, ~0.8 ms; the
first frame ~0.07 ms); after the last frame, ``coefficients()`` projects the window's 4 frames
on the mel bank and runs the DCT (~0.4 ms), then come standardisation and the model (central
costs, docs/device_time.md). The main loop calls
``step`` once per camera frame, after the force work, so a window's result goes out at most one
frame period after its last block arrived. Nothing relies on callbacks running while the loop
waits in ``snapshot()``: up to 4.8.x they do not (docs/fidelity.md).

    task = TerrainTask(contract, model, ring)
    task.begin(onset)           # onset: sample index from the detector
    result = task.step()        # None, or (impact_ticks_us, label_index, probabilities)
"""
from ulab import numpy as np

import audio_ring
import mfcc as mfcc_mod

# kept for the MFCC's transform (two n_fft arrays, 4 kB on 64-bit), given up when the heap has
# no hole for them: a fragmented heap then still computes the window (docs/budget.md). 4.5 KiB
# since the frames' from_int16_buffer: make budget's 4.4 window failed at 165.0 kB with 5 KiB
# and holds with 4.5 (clean from 159.0 kB at 7c4a478, the spare optional at start-up)
SPARE = 9 * 512


class TerrainTask:
    def __init__(self, contract, model, ring, frames_per_step=None):
        f = contract["features"]
        self.labels = contract["output"]["labels"]
        self.model = model
        self.ring = ring
        self.mfcc = mfcc_mod.MFCC(f)
        self.mean = np.array(f["standardise"]["mean"])
        self.std = np.array(f["standardise"]["std"])
        self.frames_per_step = frames_per_step
        self._frame = audio_ring.Samples(self.mfcc.n_fft)   # a frame across the ring's wrap
        self._take_spare()
        self.start = -1             # first window sample of the pending impact, -1 if none
        self.onset = 0

    def begin(self, onset):
        """Start the window of an impact whose onset is sample ``onset``."""
        m = self.mfcc
        self.onset = onset
        self.start = max(0, onset - m.pre_trigger)
        m.reset()
        if m.spare is None:         # given up for an FFT (mfcc.MFCC.add_frame): taken again
            self._take_spare()

    def _take_spare(self):
        """The spare block, if the heap has a hole for it: it is optional (without it a
        start-up with no hole for it would refuse the whole task)."""
        try:
            self.mfcc.spare = bytearray(SPARE)
        except MemoryError:
            pass

    def step(self, max_frames=None):
        """Process up to ``max_frames`` (default ``frames_per_step``) frames whose samples have
        arrived; return the result when the window is complete, else None."""
        if self.start < 0:
            return None
        m, ring = self.mfcc, self.ring
        budget = self.frames_per_step if max_frames is None else max_frames
        if budget is None:
            budget = m.n_frames
        done = 0
        while m.frames < m.n_frames and done < budget:
            first = self.start + m.frames * m.hop
            if first + m.n_fft > ring.count:
                return None
            if ring.lost(first):    # the loop fell behind: the app counts the overrun
                self.start = -1
                return None
            m.add_frame(ring.window(first, m.n_fft, self._frame))
            done += 1
        if m.frames < m.n_frames:
            return None
        x = m.coefficients()        # a new array: standardised in place
        x -= self.mean
        x /= self.std
        probs = self.model.predict_vector(x)
        best = 0
        for i in range(len(probs)):
            if probs[i] > probs[best]:
                best = i
        self.start = -1
        return ring.time_of(self.onset), best, probs

"""The paw's microphone: footstep impact sounds on six terrains, noise, gain and clipping.

All synthesis is at 16 kHz in float (full scale = 1.0) and ends in :func:`to_pcm` (mic gain,
soft knee then hard clipping at int16 full scale). Each terrain is a physical mechanism:

- concrete: a hard, rigid contact. The foot-leg structure rings: a modal impulse response,
  a sum of 4-6 exponentially decaying modes 0.6-6.5 kHz (decay 6-35 ms) after a 1-2 ms contact
  click (Hertz contact of a stiff pair is short, so the excitation is broadband).
- gravel: granular synthesis: stones knock each other for 20-70 ms after the foot lands; a
  Poisson stream of short resonant grains (stone clicks 2-6 kHz, 0.3-1 ms) with a decaying rate,
  over a soft low thump (damped 80-200 Hz) of the bed giving way.
- leaves: granular crackle of dry leaves breaking: many very short high grains (3-7.5 kHz,
  0.15-0.4 ms) spread over 40-150 ms, plus a high-passed rustle.
- snow: granular crunch of bonds in compacted snow failing: a dense stream of mid grains
  (0.9-3 kHz, 0.4-1.2 ms) over 50-120 ms, low-passed, plus a thump.
- sand: a damped low-pass burst: sand absorbs the impact; noise low-passed at 250-900 Hz with a
  2 ms attack and 12-35 ms decay, and a faint hiss of grains.
- grass: a damped low-pass burst from stems bending: noise low-passed at 1-2.6 kHz, decay
  20-60 ms, with a soft rustle.

Every impact draws its strength, duration, spectral parameters (surface variation) and a
signal-to-noise ratio; the classes overlap like real ones (loudness is random per impact).
Background: robot noise (motor whine at 120-380 Hz with harmonics, amplitude-modulated) plus
ambient pink noise.
"""
import bisect
import functools

import numpy as np
from scipy import signal

from tools.dataset import TERRAINS

SAMPLE_RATE = 16000
IMPACT_SAMPLES = 4000            # longest impact (250 ms)
SNR_DB = (3.0, 30.0)             # impact energy in its first 1000 samples over noise energy


SPREAD = 1.0                     # widening of every terrain's frequency ranges (log scale)
CALIBRATED = (0.8, 3, 0.5)       # (SPREAD, PATCHES, PATCH_OCTAVES) fitted to the paper's
                                 # Table II under its protocol (docs/calibration.md)
ACOUSTICS = {"default": (1.0, 1, 0.0), "paper": CALIBRATED}   # named (SPREAD, PATCHES,
                                 # PATCH_OCTAVES): the walk's ``acoustics=`` (Stream)
BODY_MIX = (0.0, 0.8)            # share of the paw-and-leg body resonance in an impact
PATCHES = 1                      # recording patches per terrain (1: one population)
PATCH_OCTAVES = 0.0              # spread of the patches' spectral centres (octaves, s.d.)
_SHIFT = 0.0                     # the current impact's patch shift (octaves), set by clip()


class spread:
    """``with microphone.spread(0.8, 3, 0.5): ...``: synthesise with another :data:`SPREAD`
    (restored on exit); the dataset generator's ``--spread``. ``patches``/``octaves`` set
    :data:`PATCHES` and :data:`PATCH_OCTAVES` the same way (the generator's ``--patches``)."""

    def __init__(self, value, patches=None, octaves=None):
        self.value = float(value)
        self.patches = None if patches is None else int(patches)
        self.octaves = None if octaves is None else float(octaves)

    def __enter__(self):
        global SPREAD, PATCHES, PATCH_OCTAVES
        self.saved = SPREAD, PATCHES, PATCH_OCTAVES
        SPREAD = self.value
        PATCHES = PATCHES if self.patches is None else self.patches
        PATCH_OCTAVES = PATCH_OCTAVES if self.octaves is None else self.octaves
        return self

    def __exit__(self, *exc):
        global SPREAD, PATCHES, PATCH_OCTAVES
        SPREAD, PATCHES, PATCH_OCTAVES = self.saved


def patch_shift(terrain, patch):
    """Spectral shift (octaves) of one recording patch of a terrain: a fixed draw per
    (terrain, patch), from its own stream (independent of every clip's and frame's)."""
    rng = np.random.default_rng([0xA0D1, 0x9A7C, TERRAINS.index(terrain), int(patch)])
    return float(rng.normal(0.0, 1.0)) * PATCH_OCTAVES


def _band(lo, hi):
    """A terrain's frequency range (Hz) widened by :data:`SPREAD` about its geometric centre."""
    c, h = np.sqrt(lo * hi) * 2.0 ** _SHIFT, np.sqrt(hi / lo)
    return (max(20.0, c / h ** SPREAD), min(7900.0, c * h ** SPREAD))


def _t(n):
    return np.arange(n) / SAMPLE_RATE


def _norm(x):
    """Scale to peak 1."""
    return x / (np.abs(x).max() + 1e-12)


def _lowpass(x, cutoff, order=2):
    sos = signal.butter(order, min(cutoff, 7900.0), fs=SAMPLE_RATE, output="sos")
    return signal.sosfilt(sos, x)


def _highpass(x, cutoff, order=2):
    return signal.sosfilt(_highpass_sos(order, cutoff).copy(), x)


@functools.lru_cache(maxsize=64)
def _highpass_sos(order, cutoff):
    """The Butterworth high-pass sections (kept: sand's and grass's fixed cutoffs repeat;
    host speed only), read-only: sosfilt gets a copy."""
    sos = signal.butter(order, cutoff, btype="highpass", fs=SAMPLE_RATE, output="sos")
    sos.flags.writeable = False
    return sos


def _envelope(n, attack_s, decay_s):
    t = _t(n)
    return (1.0 - np.exp(-t / max(attack_s, 1e-4))) * np.exp(-t / decay_s)


def _grains(rng, n, count, span_s, f_range, tau_range):
    """Granular stream: Poisson grain times with a decaying rate, each a resonant click."""
    times = rng.exponential(span_s / 3.0, count)
    times = times[times < n / SAMPLE_RATE - 0.01]
    exc = np.zeros(n)
    np.add.at(exc, (times * SAMPLE_RATE).astype(int), rng.normal(0.0, 1.0, len(times)))
    out = np.zeros(n)
    k = _t(int(5 * tau_range[1] * SAMPLE_RATE) + 1)
    for band in range(3):      # three grain families per impact: the surface's grain sizes
        f = rng.uniform(*f_range)
        tau = rng.uniform(*tau_range)
        kernel = np.exp(-k / tau) * np.sin(2 * np.pi * f * k)
        pick = rng.random(n) < 0.5 if band else np.ones(n, bool)
        out += signal.oaconvolve(exc * pick, kernel)[:n] * rng.uniform(0.5, 1.0)
    return out


def _concrete(rng, n):
    t = _t(n)
    x = rng.normal(0, 1, n) * np.exp(-t / rng.uniform(0.0008, 0.002)) * 0.8
    nodes = rng.integers(4, 7)
    for f in np.sort(rng.uniform(*_band(600.0, 6500.0), nodes)):
        tau = rng.uniform(0.006, 0.035) * (1000.0 / f) ** 0.3
        x += (rng.uniform(0.3, 1.0) * np.exp(-t / tau)
              * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3)))
    return x


def _thump(rng, n, f_range, tau_range):
    t = _t(n)
    f = rng.uniform(*f_range)
    return np.exp(-t / rng.uniform(*tau_range)) * np.sin(2 * np.pi * f * t)


def _gravel(rng, n):
    x = _grains(rng, n, rng.integers(60, 200), rng.uniform(0.02, 0.07), _band(2000.0, 6000.0),
                (0.0003, 0.001))
    return _norm(x) + rng.uniform(0.2, 0.6) * _thump(
        rng, n, _band(80.0, 200.0), (0.01, 0.03))


def _leaves(rng, n):
    x = _grains(rng, n, rng.integers(150, 400), rng.uniform(0.04, 0.15), _band(3000.0, 7500.0),
                (0.00015, 0.0004))
    rustle = _highpass(rng.normal(0, 1, n), rng.uniform(*_band(1500.0, 3500.0))) * _envelope(
        n, 0.005, rng.uniform(0.03, 0.1))
    return _norm(x) + rng.uniform(0.1, 0.4) * rustle


def _snow(rng, n):
    x = _grains(rng, n, rng.integers(300, 700), rng.uniform(0.05, 0.12), _band(900.0, 3000.0),
                (0.0004, 0.0012))
    x = _lowpass(x, rng.uniform(*_band(2500.0, 4500.0)))
    return _norm(x) + rng.uniform(0.2, 0.5) * _thump(
        rng, n, _band(60.0, 150.0), (0.015, 0.04))


def _burst(rng, n, cutoff_range, decay_range):
    x = _lowpass(rng.normal(0, 1, n), rng.uniform(*cutoff_range), order=4)
    return x * _envelope(n, rng.uniform(0.001, 0.003), rng.uniform(*decay_range))


def _sand(rng, n):
    x = _burst(rng, n, _band(250.0, 900.0), (0.012, 0.035))
    hiss = _highpass(rng.normal(0, 1, n), 2000.0) * _envelope(n, 0.002, 0.02)
    return _norm(x) + rng.uniform(0.02, 0.12) * hiss


def _grass(rng, n):
    x = _burst(rng, n, _band(1000.0, 2600.0), (0.02, 0.06))
    rustle = _highpass(rng.normal(0, 1, n), 3000.0) * _envelope(n, 0.01, 0.05)
    return _norm(x) + rng.uniform(0.05, 0.25) * rustle


_SYNTH = {"gravel": _gravel, "concrete": _concrete, "leaves": _leaves, "snow": _snow,
          "sand": _sand, "grass": _grass}


def _body(rng, x):
    """The paw and leg carry the sound to the microphone: a random body resonance
    (300-2500 Hz, decay 2-8 ms) mixed with the direct path, and a random strike tilt."""
    k = _t(160)
    res = (np.exp(-k / rng.uniform(0.002, 0.008))
           * np.sin(2 * np.pi * rng.uniform(300.0, 2500.0) * k))
    y = _norm(x)
    wet = signal.oaconvolve(y, res)[:len(y)]
    y = y + rng.uniform(*BODY_MIX) * _norm(wet)
    tilt = rng.uniform(-0.6, 0.6)
    return y + tilt * np.diff(y, prepend=0.0)


def impact_wave(terrain, rng, strength=1.0):
    """Float impact (IMPACT_SAMPLES,) with peak ``strength`` (full scale 1.0), clean."""
    if terrain not in _SYNTH:
        raise ValueError("unknown terrain %r (expected one of %s)" % (terrain, ", ".join(TERRAINS)))
    x = _body(rng, _SYNTH[terrain](rng, IMPACT_SAMPLES))
    x[:8] *= np.linspace(0.0, 1.0, 8)              # onset without a step at sample 0
    return strength * _norm(x)


def draw_strength(rng):
    """Random impact strength (peak, full scale 1.0): log-normal around 0.25."""
    return float(np.clip(rng.lognormal(np.log(0.25), 0.5), 0.03, 1.5))


def acoustics_preset(name):
    """(SPREAD, PATCHES, PATCH_OCTAVES) of the preset ``name`` of :data:`ACOUSTICS`."""
    if name not in ACOUSTICS:
        raise ValueError("acoustics preset %r: not one of %s" % (name, ", ".join(ACOUSTICS)))
    return ACOUSTICS[name]


def patched_impact_wave(terrain, rng, strength, acoustics):
    """:func:`impact_wave` under the (SPREAD, PATCHES, PATCH_OCTAVES) ``acoustics``; with more
    than one patch the impact's patch is drawn from ``rng`` first, as :func:`clip` does. The
    module's settings are those of ``acoustics`` only during the call and restored after it
    (so two streams with different presets, read in any order, never see each other's)."""
    global _SHIFT
    value, patches, octaves = acoustics
    with spread(value, patches, octaves):
        patch = int(rng.integers(PATCHES)) if PATCHES > 1 else None
        _SHIFT = 0.0 if patch is None else patch_shift(terrain, patch)
        try:
            return impact_wave(terrain, rng, strength)
        finally:
            _SHIFT = 0.0


def impact(terrain, rng, strength=None):
    """Clean int16 impact samples (IMPACT_SAMPLES,) at unit mic gain."""
    return to_pcm(impact_wave(terrain, rng, draw_strength(rng) if strength is None else strength))


def draw_voice(rng):
    """Parameters of one robot's background: motor whine and the noise mix."""
    return {"f0": rng.uniform(120.0, 380.0), "harmonics": rng.uniform(0.2, 1.0, 4),
            "phases": rng.uniform(0, 2 * np.pi, 4), "drift_hz": rng.uniform(0.2, 1.0),
            "mod_hz": rng.uniform(1.0, 3.0), "whine": rng.uniform(0.2, 0.8)}


def background(rng, n, level, start=0, voice=None):
    """Robot + ambient noise (n,) with RMS about ``level`` (full scale 1.0).

    The motor whine is a function of absolute time ``(start + i) / 16 kHz`` so consecutive
    chunks of one ``voice`` join up; the pink and white noise come from ``rng``.
    """
    v = draw_voice(rng) if voice is None else voice
    t = (start + np.arange(n)) / SAMPLE_RATE
    fd = v["drift_hz"]
    phase = 2 * np.pi * v["f0"] * (t - 0.02 / (2 * np.pi * fd) * np.cos(2 * np.pi * fd * t))
    whine = sum(v["harmonics"][h] / (h + 1) * np.sin((h + 1) * phase + v["phases"][h])
                for h in range(4))
    whine *= (1.0 + 0.3 * np.sin(2 * np.pi * v["mod_hz"] * t)) / 0.75
    white = rng.normal(0, 1, n)
    pink = signal.lfilter([0.049922035, -0.095993537, 0.050612699, -0.004408786],
                          [1, -2.494956002, 2.017265875, -0.522189400], white) / 0.12
    x = v["whine"] * whine + (1 - v["whine"]) * pink + 0.3 * white
    return x * (level / 0.74)          # 0.74: RMS of the unscaled mix


def to_pcm(x, gain=1.0):
    """Float -> int16 with mic gain, a soft knee above 0.8 full scale and hard clipping."""
    y = np.asarray(x, np.float64) * gain
    knee = 0.8
    over = np.abs(y) > knee
    y[over] = np.sign(y[over]) * (knee + (1 - knee)
                                  * np.tanh((np.abs(y[over]) - knee) / (1 - knee)))
    return np.clip(np.round(y * 32767.0), -32768, 32767).astype(np.int16)


def clip(terrain, rng, gain=1.0, n=SAMPLE_RATE):
    """One 1-s int16 clip with one impact at a random time in 0.2..0.6 s, plus noise.

    Returns ``(samples, info)`` with info = onset (sample), strength, snr_db (and patch when
    :data:`PATCHES` > 1: the clip is from one of the terrain's patches, drawn first, whose
    spectral shift :func:`patch_shift` moves every frequency range of the impact).
    """
    global _SHIFT
    patch = int(rng.integers(PATCHES)) if PATCHES > 1 else None
    strength = draw_strength(rng)
    _SHIFT = 0.0 if patch is None else patch_shift(terrain, patch)
    try:
        wave = impact_wave(terrain, rng, strength)
    finally:
        _SHIFT = 0.0
    snr_db = rng.uniform(*SNR_DB)
    level = np.sqrt(np.mean(wave[:1000] ** 2)) / 10 ** (snr_db / 20.0)
    x = background(rng, n, level)
    onset = int(rng.integers(int(0.2 * SAMPLE_RATE), int(0.6 * SAMPLE_RATE)))
    m = min(IMPACT_SAMPLES, n - onset)
    x[onset:onset + m] += wave[:m]
    info = {"onset": onset, "strength": round(strength, 4), "snr_db": round(float(snr_db), 2)}
    if patch is not None:
        info["patch"] = patch
    return to_pcm(x, gain), info


class Stream:
    """The continuous microphone signal of a scenario, int16 at 16 kHz, for any sample range.

    ``events(until_sample)`` returns the impacts known up to a sample, a list of
    (onset_sample, terrain, strength) in time order. Background is made in 1-s chunks seeded by
    ``(seed, chunk)`` and each impact by ``(seed, its index)``, so any read is deterministic
    whatever the order of reads. ``acoustics`` names a preset of :data:`ACOUSTICS`: the
    impacts are synthesised under it (:func:`patched_impact_wave`: each impact of a terrain
    lands on one of its recording patches, drawn from the impact's own stream); "default"
    synthesises with the module's settings as before.
    """

    def __init__(self, seed, events, gain=1.0, acoustics="default"):
        self.seed = int(seed)
        self.events = events
        self.gain = gain
        self.acoustics = acoustics
        self._preset = None if acoustics == "default" else acoustics_preset(acoustics)
        rng = np.random.default_rng([0xA0D1, self.seed])
        self.voice = draw_voice(rng)
        self.level = rng.uniform(0.003, 0.012)
        self._chunks = {}
        self._waves = {}

    def _chunk(self, c):
        x = self._chunks.get(c)
        if x is None:
            rng = np.random.default_rng([0xA0D1, self.seed, 1, c])
            x = background(rng, SAMPLE_RATE, self.level, c * SAMPLE_RATE, self.voice)
            end = (c + 1) * SAMPLE_RATE
            events = self.events(end)
            # in time order: skip those that end before this chunk without looking at them
            first = bisect.bisect_right(events, c * SAMPLE_RATE - IMPACT_SAMPLES,
                                        key=lambda e: e[0])
            for k in range(first, len(events)):
                onset, terrain, strength = events[k]
                if onset + IMPACT_SAMPLES <= c * SAMPLE_RATE or onset >= end:
                    continue
                w = self._waves.get(k)
                if w is None:
                    rng = np.random.default_rng([0xA0D1, self.seed, 2, k])
                    w = (impact_wave(terrain, rng, strength) if self._preset is None
                         else patched_impact_wave(terrain, rng, strength, self._preset))
                    self._waves[k] = w
                    while len(self._waves) > 32:
                        self._waves.pop(min(self._waves))
                lo, hi = max(onset, c * SAMPLE_RATE), min(onset + IMPACT_SAMPLES, end)
                x[lo - c * SAMPLE_RATE:hi - c * SAMPLE_RATE] += w[lo - onset:hi - onset]
            x = to_pcm(x, self.gain)
            if len(self._chunks) > 8:
                self._chunks.pop(min(self._chunks))
            self._chunks[c] = x
        return x

    def read(self, start, n):
        """Samples ``start .. start + n`` as int16 (n,)."""
        if start < 0 or n < 0:
            raise ValueError("audio range %d+%d: start and n must be >= 0" % (start, n))
        c, off = divmod(start, SAMPLE_RATE)
        if off + n <= SAMPLE_RATE:      # within one chunk (every block the board asks for)
            return self._chunk(c)[off:off + n].copy()
        out = np.empty(n, np.int16)
        pos = start
        while pos < start + n:
            c, off = divmod(pos, SAMPLE_RATE)
            m = min(SAMPLE_RATE - off, start + n - pos)
            out[pos - start:pos - start + m] = self._chunk(c)[off:off + m]
            pos += m
        return out

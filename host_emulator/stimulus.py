"""Stimulus sources: what the emulated camera sees and the microphone hears.

A source has ``frame(index, t_us) -> uint8 (160, 240)``, ``audio(start_sample, n) -> int16 (n,)``
(sample 0 is device boot, 16 kHz), ``truth_row(index, t_us) -> dict`` with keys ``t_us fx fy fz
roll pitch yaw impact terrain`` and ``impacts() -> [(t_us, terrain), ...]``.

``parse(spec)`` builds one from a spec (``--stimulus``):

- ``constant[:LEVEL]``: flat gray frames (default 128) and silence;
- ``png:DIR``: the folder's ``*.png`` files in name order, looped; each must be 240x160;
- ``wav:FILE[,loop=1]``: a 16 kHz mono 16-bit WAV, then silence (or looped);
- ``A+B``: frames and truth from the image source, sound from the audio source;
- ``KIND:ARG`` for a source the host side registers (``register``): the emulator imports no
  host tool by name. A source is registered when its module is imported, or declared in the
  repository's ``pyproject.toml`` (``[tool.host_emulator.stimulus]``, ``KIND =
  "module:function"``), which ``parse`` imports the first time a spec names KIND. The
  repository declares ``virtual`` (``virtual:walk[,unit=U,seed=S,terrain=NAME|mixed,camera=P,
  acoustics=P]``, the virtual paw and its presets, and ``virtual:stand[,...]``, the paw under a
  standing robot: ``tools/virtual_paw/plugin.py``).
"""

import os
import wave

import numpy as np

from host_emulator import plugins

HEIGHT, WIDTH = 160, 240
RATE = 16000
TRUTH_KEYS = ("t_us", "fx", "fy", "fz", "roll", "pitch", "yaw", "impact", "terrain")


class StimulusError(ValueError):
    """A stimulus spec or file is unusable; the message names the place."""


def _zero_truth(t_us):
    return {"t_us": t_us, "fx": 0.0, "fy": 0.0, "fz": 0.0, "roll": 0.0, "pitch": 0.0,
            "yaw": 0.0, "impact": 0, "terrain": ""}


class Constant:
    """A flat gray image and silence."""

    def __init__(self, level=128):
        if not 0 <= level <= 255:
            raise StimulusError("constant: level %r is outside 0..255" % level)
        self._frame = np.full((HEIGHT, WIDTH), level, dtype=np.uint8)

    def frame(self, index, t_us):
        return self._frame

    def audio(self, start_sample, n):
        return np.zeros(n, dtype=np.int16)

    def truth_row(self, index, t_us):
        return _zero_truth(t_us)

    def impacts(self):
        return []


class PngFrames(Constant):
    """Frames from a folder of 240x160 PNGs, in name order, looped; silence."""

    def __init__(self, folder):
        super().__init__()
        if not os.path.isdir(folder):
            raise StimulusError("png:%s: no such folder" % folder)
        self.paths = sorted(os.path.join(folder, name) for name in os.listdir(folder)
                            if name.lower().endswith(".png"))
        if not self.paths:
            raise StimulusError("png:%s: the folder has no .png files" % folder)
        self._cache = {}
        self.frame(0, 0)

    def frame(self, index, t_us):
        path = self.paths[index % len(self.paths)]
        pixels = self._cache.get(path)
        if pixels is None:
            from PIL import Image
            with Image.open(path) as img:
                if img.size != (WIDTH, HEIGHT):
                    raise StimulusError("%s: image is %dx%d, expected %dx%d (width x height)"
                                        % (path, img.size[0], img.size[1], WIDTH, HEIGHT))
                pixels = np.asarray(img.convert("L"), dtype=np.uint8)
            self._cache[path] = pixels
        return pixels


class WavAudio(Constant):
    """Sound from a 16 kHz mono int16 WAV file; silence (or a loop) after its end."""

    def __init__(self, path, loop=False):
        super().__init__()
        try:
            with wave.open(path, "rb") as wav:
                checks = (("channels", wav.getnchannels(), 1),
                          ("sample rate", wav.getframerate(), RATE),
                          ("sample width (bytes)", wav.getsampwidth(), 2))
                for field, got, want in checks:
                    if got != want:
                        raise StimulusError("%s: %s is %d, expected %d" % (path, field, got, want))
                data = wav.readframes(wav.getnframes())
        except (OSError, EOFError, wave.Error) as exc:
            raise StimulusError("%s: not a readable WAV file (%s)" % (path, exc)) from None
        self.samples = np.frombuffer(data, dtype="<i2").astype(np.int16)
        if not len(self.samples):
            raise StimulusError("%s: the WAV file has no samples" % path)
        self.loop = loop

    def audio(self, start_sample, n):
        total = len(self.samples)
        idx = np.arange(start_sample, start_sample + n)
        if self.loop:
            return self.samples[idx % total]
        out = np.zeros(n, dtype=np.int16)
        inside = (idx >= 0) & (idx < total)
        out[inside] = self.samples[idx[inside]]
        return out


class Combined:
    """Frames and truth from one source, sound (and impacts) from another."""

    def __init__(self, image, sound):
        self.image = image
        self.sound = sound

    def frame(self, index, t_us):
        return self.image.frame(index, t_us)

    def audio(self, start_sample, n):
        return self.sound.audio(start_sample, n)

    def truth_row(self, index, t_us):
        return self.image.truth_row(index, t_us)

    def impacts(self):
        return self.image.impacts() or self.sound.impacts()


def _options(text, spec):
    opts = {}
    for item in filter(None, text.split(",")):
        if "=" not in item:
            raise StimulusError("stimulus %r: option %r is not NAME=VALUE" % (spec, item))
        key, value = item.split("=", 1)
        opts[key.strip()] = value.strip()
    return opts


def _number(value):
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


options = _options          # for registered sources: "A=1,B=2" -> dict, errors naming the spec
number = _number

_SOURCES = {}               # kind -> factory(arg, spec) -> source
PYPROJECT = plugins.PYPROJECT


def register(kind, factory):
    """Make specs ``KIND:ARG`` build ``factory(arg, spec)``, which returns a source (the
    interface in the module docstring) or raises :class:`StimulusError` naming ``spec``."""
    if kind in _BUILT_IN:
        raise ValueError("stimulus kind %r is built in" % kind)
    _SOURCES[kind] = factory


def declared(path=PYPROJECT):
    """``{kind: "module:function"}`` from ``[tool.host_emulator.stimulus]`` of ``path``."""
    return plugins.declared("stimulus", path, StimulusError)


def _factory(kind, spec):
    if kind in _SOURCES:
        return _SOURCES[kind]
    target = declared().get(kind)
    if target is None:
        return None
    factory = plugins.load(target, "stimulus", "stimulus %r" % spec, StimulusError)
    if factory is not None:
        register(kind, factory)
    if kind not in _SOURCES:
        raise StimulusError("stimulus %r: %s registers no source %r" % (spec, target, kind))
    return _SOURCES[kind]


def _one(part, spec):
    kind, _, arg = part.partition(":")
    if kind == "constant":
        try:
            return Constant(int(arg) if arg else 128)
        except ValueError:
            raise StimulusError("stimulus %r: constant level %r is not an integer"
                                % (spec, arg)) from None
    if kind == "png":
        if not arg:
            raise StimulusError("stimulus %r: png needs a folder (png:DIR)" % spec)
        return PngFrames(arg)
    if kind == "wav":
        path, _, rest = arg.partition(",")
        if not path:
            raise StimulusError("stimulus %r: wav needs a file (wav:FILE)" % spec)
        opts = _options(rest, spec)
        return WavAudio(path, loop=opts.pop("loop", "0") not in ("0", "false", "no"))
    factory = _factory(kind, spec)
    if factory is not None:
        return factory(arg, spec)
    known = list(_BUILT_IN) + sorted(set(_SOURCES) | set(declared()))
    raise StimulusError("stimulus %r: unknown source %r (known: %s)"
                        % (spec, kind, ", ".join(known)))


_BUILT_IN = ("constant", "png", "wav")


def parse(spec):
    """Build a stimulus source from a spec string (see the module docstring)."""
    if not isinstance(spec, str):
        return spec
    parts = [_one(part, spec) for part in spec.split("+")]
    if len(parts) == 1:
        return parts[0]
    if len(parts) != 2:
        raise StimulusError("stimulus %r: combine at most one image and one audio source" % spec)
    image, sound = parts
    if isinstance(image, WavAudio) and not isinstance(sound, WavAudio):
        image, sound = sound, image
    return Combined(image, sound)

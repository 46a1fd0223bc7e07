"""Firmware configuration from ``config.json`` at the flash root (docs/configuration.md).

``load(path)`` always returns a complete configuration: the defaults below, overridden by
every valid entry of the file. A file that is too big, not UTF-8, not JSON, an unknown key or
a value of the wrong type or out of its range leaves the default in place for that entry and
is reported as one line of text (the app raises the CONFIG fault with it). A missing file is
not a fault. Nothing here raises: whatever goes wrong (MemoryError included) is a problem text.
"""
import json
import os

MAX_BYTES = 4096                # the file is read whole; anything bigger is refused unread

DEFAULTS = {
    "mode": "run",                  # "run": force + terrain; "collect": frames/audio for the rig
    "link": "usb",                  # "usb" (USB_VCP) or "uart"
    "uart": {"id": 4, "baud": 921600},
    "tasks": {"force": True, "terrain": True},
    "detector": {
        "ratio": 3.0,               # trigger when a 2 ms chunk RMS exceeds ratio x noise floor
        "min_level": 100,           # ... and this absolute RMS level (int16 counts)
        "refractory_ms": 300,       # one trigger per footstep (steps are >= 400 ms apart)
        "floor_ms": 500,            # time constant of the adaptive noise floor
        "low_ratio": 1.6,           # onset back-dated over the chunks above low_ratio x floor
        "lookback_ms": 32,          # ... just before the trigger, at most this long (0: off)
    },
    "collect": {"frame": "full", "audio": "request"},
    "status_ms": 1000,
    "watchdog_ms": 5000,            # machine.WDT timeout; 0: no watchdog
}

EXTRA = {"uart.id": ("LP1",), "watchdog_ms": (0,)}    # accepted besides the range below

# (low, high) of every number, inclusive
RANGES = {
    "uart.id": (1, 9),
    "uart.baud": (1200, 12000000),
    "detector.ratio": (1.0, 1000.0),
    "detector.min_level": (1, 32767),
    "detector.refractory_ms": (10, 10000),
    "detector.floor_ms": (10, 60000),
    "detector.low_ratio": (1.0, 1000.0),
    "detector.lookback_ms": (0, 32),    # the detector keeps one previous 32 ms unit
    "status_ms": (100, 10000),
    "watchdog_ms": (1000, 32000),   # machine.WDT takes at most 32767 ms
}

CHOICES = {
    "mode": ("run", "collect"),
    "link": ("usb", "uart"),
    "collect.frame": ("full", "half"),
    "collect.audio": ("request", "stream"),
}


def _copy(d):
    return {k: (_copy(v) if isinstance(v, dict) else v) for k, v in d.items()}


def _check(path, default, value):
    """Return None if ``value`` may replace ``default`` at ``path``, else the reason."""
    if isinstance(value, (str, int)) and not isinstance(value, bool) and value in EXTRA.get(
            path, ()) and type(value) is type(EXTRA[path][0]):
        return None
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "must be true or false"
    if isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return "must be a number"
        if isinstance(default, int) and not isinstance(value, int):
            return "must be an integer"
        lo, hi = RANGES[path]
        if not lo <= value <= hi:         # also false for nan
            return "must be in %s..%s" % (lo, hi)
        return None
    if isinstance(default, str):
        choices = CHOICES[path]
        return None if value in choices else "must be one of " + "|".join(choices)
    return "unsupported"


def _printable(text):
    """``text`` with anything but printable ASCII as "?" (a key may hold any character)."""
    out = ""
    for ch in text:
        out += ch if " " <= ch <= "~" else "?"
    return out


def _merge(into, user, prefix, problems):
    for key in user:
        path = prefix + key
        if key not in into:
            problems.append("unknown key " + _printable(path[:24]))
            continue
        default, value = into[key], user[key]
        if isinstance(default, dict):
            if isinstance(value, dict):
                _merge(default, value, path + ".", problems)
            else:
                problems.append(path + " must be an object")
            continue
        why = _check(path, default, value)
        if why:
            problems.append(path + " " + why)
        else:
            into[key] = value


def parse(text):
    """Configuration from JSON ``text``: (config, problem text or None)."""
    cfg = _copy(DEFAULTS)
    try:
        user = json.loads(text)
    except ValueError:
        return cfg, "config.json: not valid JSON"
    if not isinstance(user, dict):
        return cfg, "config.json: top level must be an object"
    problems = []
    _merge(cfg, user, "", problems)
    if problems:
        return cfg, "config.json: " + "; ".join(problems)
    return cfg, None


def load(path="config.json"):
    """Configuration from the file at ``path`` (defaults if it does not exist)."""
    try:
        size = os.stat(path)[6]
    except OSError:
        return _copy(DEFAULTS), None        # no file: the defaults, no fault
    try:
        if size > MAX_BYTES:
            return _copy(DEFAULTS), "config.json: %d bytes, at most %d" % (size, MAX_BYTES)
        with open(path, "rb") as f:
            # read(n) allocates n bytes before it reads (stream_read_generic, py/stream.c):
            # the file's own size, not the 16 kB limit, which a fragmented heap may not have
            raw = f.read(size)
        try:
            text = raw.decode()
        except ValueError:                  # UnicodeError on MicroPython and CPython
            return _copy(DEFAULTS), "config.json: not UTF-8"
        return parse(text)
    except MemoryError:
        return _copy(DEFAULTS), "config.json: MemoryError"
    except Exception as e:                  # any exception: a directory, a read error...
        return _copy(DEFAULTS), "config.json: %s %s" % (type(e).__name__, e)

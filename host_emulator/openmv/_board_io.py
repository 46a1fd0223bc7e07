"""Pins, hardware timers and the RNG of the Nicla Vision, shared by ``pyb`` and ``machine``.

Sources (MicroPython of each release: ``ports/stm32`` at the OpenMV fork's submodule commit,
``docs/fidelity.md`` names them):

- ``Pin`` (``pin.c``, ``pin_named_pins.c``): ``Pin(id, mode=-1, pull=-1, *, value=None,
  alt=-1)``; ``id`` is a Pin, a board name of the board's ``pins.csv`` (``LED_BLUE``...) or a
  cpu name (``PA9``...), anything else ValueError "Pin(X) doesn't exist". ``pyb.Pin`` and
  ``machine.Pin`` are the same class. The three LED pins are the LEDs ``pyb.LED(1..3)`` drive
  (``MICROPY_HW_LED_ON(pin)`` is ``mp_hal_pin_low``: an LED is on while its pin is 0). Other
  pins keep the level written; an input reads its pull (1 with PULL_UP, else 0; inferred,
  nothing is wired).
- ``Timer`` (``timer.c``): ``Timer(id, freq=...|period=, prescaler=)`` on the timers the
  STM32H747 has (1-8, 12-17); 3 and 6 are reserved by the board (``MICROPY_HW_TIM_IS_RESERVED``).
  Prescaler and period come from ``compute_prescaler_period_from_freq``; the interrupt fires
  every ``prescaler * (period + 1) / source_freq`` seconds with a source clock of 200 MHz
  (APB timer clock at HCLK 200 MHz; inferred from the 400 MHz CPU). The callback is a hard
  interrupt (``timer_handle_irq_channel``): it runs at once, between two statements or inside a
  sleep, with the heap locked (an allocation is ``MemoryError``) and the scheduler locked; an
  exception disables the callback and prints "uncaught exception in Timer(N) interrupt
  handler" and the traceback.
- ``rng()`` is ``rng_get() >> 2`` (30 random bits); the emulator's generator is seeded per
  board so runs are reproducible.
"""

import random

from host_emulator import runtime
from host_emulator.openmv import _surface

_LED_PINS = {"LED_RED": 1, "LED_GREEN": 2, "LED_BLUE": 3, "LEDR": 1, "LEDG": 2, "LEDB": 3}
_LED_CPU = {"PE3": 1, "PC13": 2, "PF4": 3}


def _state():
    return runtime.device().state.setdefault("board_io", {"pins": {}, "timers": {},
                                                          "rng": random.Random(0x0E1C1A)})


def _leds():
    from host_emulator.openmv import pyb
    return pyb._pyb_state()


def rng():
    return _state()["rng"].getrandbits(32) >> 2


# --- pins ------------------------------------------------------------------------------------
def _pin_names():
    profile = runtime.device().profile
    data = _surface.names(profile.name) or {}
    pins = data.get("pins") or {}
    return set(pins.get("board", ())), set(pins.get("cpu", ()))


class Pin:
    """A GPIO pin (``pyb.Pin`` is ``machine.Pin``)."""

    IN = 0
    OUT = OUT_PP = 1
    OPEN_DRAIN = OUT_OD = 0x11
    ALT = AF_PP = 2
    ALT_OPEN_DRAIN = AF_OD = 0x12
    ANALOG = 3
    PULL_NONE = 0
    PULL_UP = 1
    PULL_DOWN = 2
    IRQ_RISING = 0x10110000
    IRQ_FALLING = 0x10210000

    _MODES = (IN, OUT, OPEN_DRAIN, ALT, ALT_OPEN_DRAIN, ANALOG)

    def __init__(self, id, mode=-1, pull=-1, *, value=None, alt=-1):
        if isinstance(id, Pin):
            self._name = id._name
        elif isinstance(id, str):
            board, cpu = _pin_names()
            if id not in board and id not in cpu:
                raise ValueError("Pin(%s) doesn't exist" % id)
            self._name = id
        else:
            raise ValueError("Pin(%s) doesn't exist" % (id,))
        if mode != -1 or pull != -1 or value is not None:
            self.init(mode, pull, value=value, alt=alt)

    def _pin_state(self):
        pins = _state()["pins"]
        return pins.setdefault(self._led() or self._name, {"mode": self.IN, "pull": 0, "out": 0})

    def _led(self):
        return _LED_PINS.get(self._name) or _LED_CPU.get(self._name)

    def init(self, mode=-1, pull=-1, *, value=None, alt=-1):
        st = self._pin_state()
        if mode != -1:
            if mode not in self._MODES:
                raise ValueError("invalid pin mode: %d" % mode)
            st["mode"] = mode
        if pull != -1:
            if pull not in (0, 1, 2):
                raise ValueError("invalid pin pull: %d" % pull)
            st["pull"] = pull
        if value is not None:
            self.value(value)
        return None

    def value(self, value=None):
        led = self._led()
        if value is None:
            if led is not None:
                return 0 if _leds()["leds"].get(led, 0) else 1
            st = self._pin_state()
            if st["mode"] in (self.OUT, self.OPEN_DRAIN):
                return st["out"]
            return 1 if st["pull"] == self.PULL_UP else 0
        level = 1 if value else 0
        if led is not None:
            state = _leds()
            state["leds"][led] = 0 if level else 255
            state["led_log"].append((runtime.device().now_us(), led, state["leds"][led]))
        else:
            self._pin_state()["out"] = level
        return None

    __call__ = value

    def on(self):
        self.value(1)

    def off(self):
        self.value(0)

    high = on
    low = off

    def name(self):
        return self._name

    def mode(self):
        return self._pin_state()["mode"]

    def pull(self):
        return self._pin_state()["pull"]

    def __repr__(self):
        return "Pin(Pin.cpu.%s, mode=Pin.%s)" % (self._name, {
            0: "IN", 1: "OUT", 0x11: "OPEN_DRAIN", 2: "ALT", 0x12: "ALT_OPEN_DRAIN",
            3: "ANALOG"}[self._pin_state()["mode"]])


# --- hardware timers ---------------------------------------------------------------------------
_TIMER_IDS = (1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14, 15, 16, 17)
_RESERVED = (3, 6)
_SOURCE_HZ = 200_000_000


def _prescaler_period(tim_id, freq):
    """``compute_prescaler_period_from_freq`` (timer.c): (prescaler, period) register values."""
    mask = 0xFFFFFFFF if tim_id in (2, 5) else 0xFFFF
    prescaler = 1
    if isinstance(freq, float):
        if freq <= 0:
            raise ValueError("must have positive freq")
        while freq < 1 and prescaler < 6553:
            prescaler *= 10
            freq *= 10.0
        period = int(_SOURCE_HZ / freq)
    else:
        freq = _int(freq)
        if freq <= 0:
            raise ValueError("must have positive freq")
        period = _SOURCE_HZ // freq
    period = max(1, period)
    while period > mask:
        if period % 5 == 0:
            prescaler, period = prescaler * 5, period // 5
        elif period % 3 == 0:
            prescaler, period = prescaler * 3, period // 3
        else:
            prescaler, period = prescaler << 1, period >> 1
    return (prescaler - 1) & 0xFFFF, (period - 1) & mask


def _int(value):
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float):
            raise TypeError("can't convert float to int")
        raise TypeError("can't convert %s to int" % type(value).__name__)
    return value


class Timer:
    """A hardware timer (``pyb.Timer``); one object per timer id, as on the board."""

    UP, DOWN, CENTER = 0, 0x10, 0x20

    def __new__(cls, id, *args, **kwargs):
        tim_id = _int(id)
        if tim_id not in _TIMER_IDS:
            raise ValueError("Timer(%d) doesn't exist" % tim_id)
        if tim_id in _RESERVED:
            raise ValueError("Timer(%d) is reserved" % tim_id)
        timers = _state()["timers"]
        obj = timers.get(tim_id)
        if obj is None:
            obj = timers[tim_id] = object.__new__(cls)
            obj._id, obj._callback, obj._prescaler, obj._period = tim_id, None, None, None
            obj._gen = 0
            obj._started_us = 0
        return obj

    def __init__(self, id, *args, **kwargs):
        if args or kwargs:
            self.init(*args, **kwargs)

    def __repr__(self):
        if self._period is None:
            return "Timer(%d)" % self._id
        return "Timer(%d, freq=%d, prescaler=%d, period=%d, mode=UP, div=1)" % (
            self._id, self.freq(), self._prescaler, self._period)

    def init(self, *, freq=None, prescaler=-1, period=-1, mode=0, div=1, callback=None,
             deadtime=0, brk=0):
        if freq is not None:
            self._prescaler, self._period = _prescaler_period(self._id, freq)
        elif prescaler != -1 and period != -1:
            self._prescaler, self._period = _int(prescaler) & 0xFFFF, _int(period)
        else:
            raise TypeError("must specify either freq, period, or prescaler and period")
        self._started_us = runtime.device().now_us()
        self._gen += 1
        if callback is not None:
            self.callback(callback)
        elif self._callback is not None:
            self._arm()
        return None

    def deinit(self):
        self.callback(None)
        self._period = None

    def _interval_us(self):
        return (self._prescaler + 1) * (self._period + 1) * 1e6 / _SOURCE_HZ

    def callback(self, fn):
        if fn is None:
            self._callback = None
            self._gen += 1
            return None
        if not callable(fn):
            raise ValueError("callback must be None or a callable object")
        self._callback = fn
        self._gen += 1
        if self._period is not None:
            self._arm()
        return None

    def _arm(self):
        dev = runtime.device()
        gen = self._gen
        interval = self._interval_us()
        due = [dev.now_us() + interval]

        def fire(d):
            if self._gen != gen or self._callback is None:
                return
            _hard_irq(d, self, self._callback)
            if self._gen == gen and self._callback is not None:
                due[0] += interval
                d.add_timer(int(round(due[0])), fire)
        dev.add_timer(int(round(due[0])), fire)

    def freq(self):
        if self._period is None:
            raise ValueError("Timer(%d) is not initialised" % self._id)
        return int(_SOURCE_HZ // ((self._prescaler + 1) * (self._period + 1)))

    def prescaler(self):
        return self._prescaler

    def period(self):
        return self._period

    def source_freq(self):
        return _SOURCE_HZ

    def counter(self):
        if self._period is None:
            return 0
        ticks = (runtime.device().now_us() - self._started_us) * _SOURCE_HZ / 1e6
        return int(ticks // (self._prescaler + 1)) % (self._period + 1)


def _hard_irq(dev, tim, fn):
    """Run a timer callback as ``timer_handle_irq_channel`` does."""
    dev.heap.locked += 1
    was = dev._dispatching
    dev._dispatching = True             # mp_sched_lock: no scheduled callback inside
    try:
        dev._call(fn, tim)              # traced and charged, also when fired from the tracer
    except Exception as exc:
        tim._callback = None
        tim._gen += 1
        dev.print("uncaught exception in Timer(%d) interrupt handler" % tim._id)
        dev.print_exception(exc)
    finally:
        dev._dispatching = was
        dev.heap.locked -= 1


for _cls, _qual in ((Pin, "pyb.Pin"), (Timer, "pyb.Timer")):
    _surface.guard_class(_cls, _qual)

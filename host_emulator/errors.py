"""What ends or disturbs a run of board code: the exceptions the emulated device raises.

``EmulatorMemoryError`` is the board's MemoryError (the heap and frame-buffer models raise it);
the others are BaseExceptions, so board ``except Exception`` cannot swallow them: the runner
(``host_emulator.runner``) ends the run on them, or boots the board again after a
:class:`Reset`. All are re-exported by ``host_emulator.runtime``.
"""


class EmulatorMemoryError(MemoryError):
    """Raised like the board's MemoryError, with the board's message text."""


class TimeLimit(BaseException):
    """The run's device-time limit was reached; the runner ends the run with exit status 0."""


class HardFault(BaseException):
    """What the board would do next is undefined (C used memory the GC had freed, say): the
    run ends at once with exit status 3 and this message. Board ``except`` cannot catch it."""


class Reset(BaseException):
    """The board resets (``machine.reset()``, or the watchdog ran out: :meth:`Device.arm_watchdog`).

    Nothing of board code runs after it (board ``except`` cannot catch it); the runner boots the
    same device again (:meth:`Device.reboot`) and runs ``main.py`` anew. ``cause`` is what
    ``machine.reset_cause()`` reports on the next boot (``machine.WDT_RESET`` ...)."""

    def __init__(self, cause, why):
        BaseException.__init__(self, why)
        self.cause = cause
        self.why = why

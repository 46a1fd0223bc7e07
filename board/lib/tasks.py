"""The loop's tasks, each in its own guard: exceptions counted and named under the LOOP fault.

    tasks = Tasks(faults)
    try:
        force_work()
    except Exception as e:
        tasks.fail(T_FORCE, e)      # loop_errors + 1, LOOP fault "force: ValueError x"
    tasks.period()                  # once per status: texts of tasks that ran clean go

A task failing on every pass keeps its text; one that stopped failing loses it after a whole
status period without an exception. ``fail`` allocates nothing when the heap is exhausted (a
MemoryError, or formatting the text fails): the texts for that case are made at import.
"""
import faults as F

T_CAMERA, T_FORCE, T_AUDIO, T_REQUESTS, T_STATUS, T_HELLO, T_LOOP = 0, 1, 2, 3, 4, 5, 6
NAMES = ("camera", "force", "audio", "requests", "status", "hello", "loop")
MEMORY = ("camera: MemoryError", "force: MemoryError", "audio: MemoryError",
          "requests: MemoryError", "status: MemoryError", "hello: MemoryError",
          "loop: MemoryError")


def short(e):
    """``"ValueError text"`` of an exception; ``"MemoryError"`` if that cannot be made."""
    try:
        return "%s %s" % (type(e).__name__, e)
    except MemoryError:
        return "MemoryError"


class Tasks:
    def __init__(self, faults):
        self.faults = faults
        self.errors = 0                     # loop_errors: every exception since start
        self._failed = 0                    # a bit per task that failed since period()

    def fail(self, task, e):
        """An exception in ``task``: count it, name it under the LOOP fault."""
        self.errors += 1
        self._failed |= 1 << task
        text = MEMORY[task]
        if not isinstance(e, MemoryError):
            try:
                text = NAMES[task] + ": " + short(e)
            except MemoryError:
                pass
        self.faults.set(F.LOOP, text, NAMES[task])

    def period(self):
        """A status period ended: a task's LOOP text stays for one period after it failed."""
        failed = self._failed
        for i in range(len(NAMES)):
            if not failed & (1 << i):
                self.faults.clear(F.LOOP, NAMES[i])
        self._failed = 0

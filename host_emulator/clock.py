"""The device's clock and scheduler: virtual time, timers, scheduled callbacks, the time limit.

:class:`Clock` is the base of :class:`host_emulator.runtime.Device`, which supplies ``stats``
(the run's counters) and the board's console for :meth:`Clock.print_exception`. Time moves
only when board code works (``charge``, and the line tracer of :mod:`host_emulator.tracer`
adding to ``_t`` and calling :meth:`Clock._event` once ``_t`` reaches ``_next``) or waits
(``wait_until``, ``wait_for``). The contract is the docstring of ``host_emulator.runtime``.
"""

import heapq
import sys
import time

from host_emulator.errors import TimeLimit

_gettrace = sys.gettrace
_INF = float("inf")


class Clock:
    """Virtual clock (us), timers of periodic sources, the ``micropython.schedule`` queue,
    realtime pacing and the run's device-time limit (:class:`TimeLimit`)."""

    SCHEDULE_DEPTH = 8          # micropython.schedule queue on stm32
    PACE_US = 1000              # realtime runs re-align with the wall clock this often

    def __init__(self, seconds=None, realtime=False):
        self.sched_locked = False   # an exception left a static node: scheduler locked for good
        self.keyboard_interrupt = False     # Ctrl-C arrived on USB: raised at the next check
        self.stop_us = None if seconds is None else float(seconds) * 1e6
        self.realtime = realtime
        self.tracer = None      # set by the tracer while board code runs under cost accounting
        self.console = None     # board stdout (set by boardlib); None means host stdout
        self.format_exception = None    # board traceback text (set by boardlib)
        self._t = 0.0
        self._queue = []        # pending scheduled callbacks, FIFO: (fn, arg, node)
        self._timers = []       # heap of (due_us, order, fire) for periodic sources
        self._order = 0
        self._dispatching = False
        self._next = 0.0        # earliest device time at which _event() has work
        self._wall0 = None      # wall clock at device time 0, set by the first pacing
        self._pace_at = 0.0
        self._host_timers = set()   # timers of the host side (rx bytes): they survive a reset
        self._untraced = 0      # depth of untraced() calls: the tracer is off on purpose

    # clock -------------------------------------------------------------
    def now_us(self):
        return int(self._t)

    def charge(self, us):
        """Spend ``us`` of device time on work (a C call: interrupts fire, timers run, but no
        scheduled callback runs until board code reaches its next statement)."""
        self._t += us
        self.stats["busy_us"] += us
        if self._t >= self._next:
            self._event(deliver=False)

    def wait_until(self, t_us, deliver=True):
        """Idle until ``t_us``. Interrupts (timers) fire at their due times; with ``deliver``
        scheduled callbacks run as they fall due, as ``mp_hal_delay_ms`` runs them. A C wait
        that does not handle pending events (``deliver=False``: the 4.x snapshot, USB
        transmit) leaves them queued for the next statement of board code."""
        # The hot path of every sleep: _rearm, _fire_timers, _update_next, _raise_pending,
        # _deliverable and _check_stop inlined (same steps in the same order; a Python call
        # costs the host a trace event too).
        if self.tracer is not None and _gettrace() is None and not self._untraced:
            self.tracer.rearm()
        stop = self.stop_us
        if stop is not None and t_us > stop:
            self.wait_until(stop, deliver)
            raise TimeLimit()
        timers = self._timers
        stats = self.stats
        if self._t < t_us and (stop is None or t_us < stop) \
                and (not timers or timers[0][0] > t_us) \
                and not self.keyboard_interrupt and not self.realtime \
                and not (self._queue and not self._dispatching and not self.sched_locked):
            # nothing falls due before t_us (no timer, nothing to deliver, no stop): the
            # loop below would idle straight to t_us; the same steps, once
            nxt = timers[0][0] if timers else _INF
            if stop is not None and stop < nxt:
                nxt = stop
            self._next = nxt
            stats["idle_us"] += max(0.0, t_us - self._t)
            self._t = max(self._t, t_us)
            return
        while True:
            if timers and timers[0][0] <= self._t:
                self._fire_timers(self._t)
                timers = self._timers
            else:                                   # _update_next()
                nxt = timers[0][0] if timers else _INF
                if (self._queue and not self._dispatching and not self.sched_locked) \
                        or self.keyboard_interrupt:
                    nxt = self._t
                if stop is not None and stop < nxt:
                    nxt = stop
                if self.realtime:
                    nxt = min(nxt, self._pace_at)
                self._next = nxt
            if deliver:
                if self.keyboard_interrupt and not self._dispatching:
                    self.keyboard_interrupt = False
                    raise KeyboardInterrupt()
                if self._queue and not self._dispatching and not self.sched_locked:
                    self._run_pending()
                    timers = self._timers
                    continue
            if self._t >= t_us:
                if stop is not None and self._t >= stop:
                    self._next = 0.0
                    raise TimeLimit()
                return
            nxt = timers[0][0] if timers else t_us
            target = min(t_us, nxt)
            if self.realtime:
                target = min(target, self._t + self.PACE_US)
            stats["idle_us"] += max(0.0, target - self._t)
            self._t = max(self._t, target)
            if self.realtime:
                self._pace()

    def wait_for(self, cond, deadline_us, deliver=True):
        """Idle until ``cond()`` holds or ``deadline_us`` passes; return ``cond()``."""
        while not cond():
            if self._t >= deadline_us:
                return False
            step = deadline_us
            if self._timers:
                step = min(step, max(self._timers[0][0], self._t + 1))
            if self.realtime:
                step = min(step, self._t + self.PACE_US)
            self.wait_until(step, deliver)
        return True

    # events ------------------------------------------------------------
    def add_timer(self, due_us, fire, host=False):
        """Call ``fire(device)`` at device time ``due_us`` (used by periodic sources).

        ``host=True``: a host-side event (bytes the host sends): it survives a board reset,
        which drops every timer of the board's own peripherals."""
        self._order += 1
        heapq.heappush(self._timers, (due_us, self._order, fire))
        if host:
            self._host_timers.add(self._order)
        self._next = min(self._next, due_us)

    def _fire_timers(self, limit_us):
        while self._timers and self._timers[0][0] <= limit_us:
            due, _, fire = heapq.heappop(self._timers)
            if due > self._t:
                self._t = float(due)
            fire(self)
        self._update_next()

    def schedule(self, fn, arg, node=False):
        """micropython.schedule: queue fn(arg); RuntimeError when 8 are already pending.

        ``node=True`` mirrors ``mp_sched_schedule_node``: a static node outside the queue."""
        if not node and sum(1 for entry in self._queue if not entry[2]) >= self.SCHEDULE_DEPTH:
            raise RuntimeError("schedule queue full")
        self._queue.append((fn, arg, node))
        self._next = self._t

    def _deliverable(self):
        return bool(self._queue) and not self._dispatching and not self.sched_locked

    def _raise_pending(self):
        if self.keyboard_interrupt and not self._dispatching:
            self.keyboard_interrupt = False
            raise KeyboardInterrupt()

    def poll(self):
        """Deliver timers due by now and pending callbacks (between statements)."""
        self._fire_timers(self._t)
        self._raise_pending()
        if self._deliverable():
            self._run_pending()

    def _event(self, deliver=True):
        if self.tracer is not None and _gettrace() is None and not self._untraced:
            self.tracer.rearm()
        self._fire_timers(self._t)
        if deliver:                     # poll(), its timers fired above
            self._raise_pending()
            if self._queue and not self._dispatching and not self.sched_locked:
                self._run_pending()
        if self.realtime and self._t >= self._pace_at:
            self._pace()
        self._check_stop()
        self._update_next()

    def _check_stop(self):
        if self.stop_us is not None and self._t >= self.stop_us:
            self._next = 0.0
            raise TimeLimit()

    def _update_next(self):
        # _deliverable() inlined; ``if b < a: a = b`` is min(a, b) (a hot path)
        timers = self._timers
        nxt = timers[0][0] if timers else _INF
        if (self._queue and not self._dispatching and not self.sched_locked) \
                or self.keyboard_interrupt:
            nxt = self._t
        stop = self.stop_us
        if stop is not None and stop < nxt:
            nxt = stop
        if self.realtime and self._pace_at < nxt:
            nxt = self._pace_at
        self._next = nxt

    def anchor(self, wall0=None):
        """Pin device time 0 of a realtime run to ``time.monotonic()`` reading ``wall0`` (now
        by default) and return it: the device clock then never runs ahead of wall0 + t."""
        self._wall0 = time.monotonic() - self._t / 1e6 if wall0 is None else wall0
        return self._wall0

    def _pace(self):
        """Sleep until the wall clock (``time.monotonic``) has caught up with the virtual clock."""
        if self._wall0 is None:
            self.anchor()
        ahead = self._t / 1e6 - (time.monotonic() - self._wall0)
        if ahead > 0:
            time.sleep(ahead)
        self._pace_at = self._t + self.PACE_US

    def _run_pending(self):
        """``mp_handle_pending_tail`` (py/scheduler.c@v1.19.1 .. v1.27.0): every pending static
        node runs, unprotected: an exception from one propagates into the board code that was
        interrupted and the scheduler is left locked for good (``mp_sched_unlock`` is never
        reached), so no scheduled callback of any kind runs again. Then at most one queued
        ``micropython.schedule`` callback runs through ``mp_call_function_1_protected``: its
        exception is printed as a traceback on stdout (the USB stream) and swallowed."""
        self._dispatching = True
        try:
            nodes = [entry for entry in self._queue if entry[2]]
            for entry in nodes:
                self._queue.remove(entry)
                try:
                    self._call(entry[0], entry[1])
                except Exception:
                    self.sched_locked = True
                    self.stats["scheduler_locked_at_us"] = self.now_us()
                    raise
            item = next((entry for entry in self._queue if not entry[2]), None)
            if item is not None:
                self._queue.remove(item)
                try:
                    self._call(item[0], item[1])
                except Exception as exc:            # mp_call_function_1_protected
                    self.stats["callback_errors"] = self.stats.get("callback_errors", 0) + 1
                    self.print_exception(exc)
        finally:
            self._dispatching = False
            self._update_next()

    def _call(self, fn, arg):
        if self.tracer is not None:
            # re-enable tracing for board code run from inside the line tracer (a callback
            # delivered at a line event): sys.call_tracing alone does not (CPython 3.11 traces
            # nothing it runs from inside a trace function until the trace is set again)
            sys.call_tracing(self._call_traced, (fn, arg))
        else:
            fn(arg)

    def _call_traced(self, fn, arg):
        sys.settrace(self.tracer.trace)
        fn(arg)

    def untraced(self, fn, *args):
        """``fn(*args)`` with the line tracer suspended, for host-only work (a stimulus
        source, a shim's own computation): CPython then skips the tracer's global function on
        each of its Python calls (~0.25 us of host time each). Device time is unchanged: the
        tracer charges board code only, and what ``fn`` charges is charged as ever. A
        scheduled callback delivered inside (``wait_until``) is traced and charged as usual
        (the rest of ``fn`` is then traced too)."""
        trace = _gettrace()
        if trace is None:
            return fn(*args)
        self._untraced += 1
        sys.settrace(None)
        try:
            return fn(*args)
        finally:
            sys.settrace(trace)
            self._untraced -= 1

    def print_exception(self, exc):
        """A traceback as the firmware prints it (``mp_obj_print_exception``) on stdout."""
        fmt = self.format_exception
        text = fmt(exc) if fmt is not None else "%s: %s\n" % (type(exc).__name__, exc)
        (self.console or sys.stdout).write(text)

    def _rearm(self):
        # CPython drops the trace function when an exception leaves it (a callback raised
        # between statements and board code caught it): put it back on the next device call.
        if self.tracer is not None and sys.gettrace() is None and not self._untraced:
            self.tracer.rearm()

"""The ``make budget`` heap scenario on the Cortex-M7 instrument: the exact 32-bit GC heap peak.

    python -m tools.armsim.heap [--profile 4.4] [--frames 430] [--head] [--scan-window 16]
                                [--scan-step 1] [--workers 2] [--no-scan]

``tools/budget.py`` runs board code with the stand-ins of ``tools/mpstubs`` on the 64-bit unix
port, an upper bound of the board's heap (boxed floats, 8-byte pointers, 32-byte blocks). Here
the same flash image (``tools.deploy.stage``), the same stand-ins (as ``.mpy``), the same control
file (frames, impacts every 20 audio blocks, model facts) and the same measures (the lowest
heap from which every KiB up to the board's runs clean, a downward scan, and the smallest heap
at which boot plus the run completes clean, a 1 KiB bisection; each minus the same figure for a
``main.py`` that only imports the stand-ins, minus the host-only frame-buffer pixels) run on
the instrument: MicroPython v1.27.0 built for the Cortex-M7 with object representation C,
16-byte GC blocks and the **real ulab** (the stand-in ``ulab`` of ``tools/mpstubs/common`` is
left out of the image, so board code's arrays are ulab's own C objects).

How the guest is set up (``GUEST`` below): the whole flash image and the stand-ins are one
ROMFS image that QEMU loads into the board's PSRAM (0x60000000, outside the GC heap) and that
the guest mounts at ``/`` with ``vfs.VfsRom``: file text and model weights are read from there
(as the board reads its flash), the stand-ins' bytecode runs in place. ``/.stubs/ctl`` is a
small Python filesystem: ``control.json`` from the ROMFS and ``usb.bin``, a sink that writes
what board code sends on USB into PSRAM, printed as hex when the run ends and decoded here
(``tools/pawlink/decoder.py``), so a loop error in a status message fails a run as in
``tools/budget.py``. A heap smaller than the build's is made by holding one block at the bottom
of the heap right after the mounts, leaving exactly the requested free bytes.

Builds: ``/work/build/armsim-heap/<profile>/firmware.elf``, made by ``tools/armsim/build.sh``
with ``HEAP=`` (1 MiB: room for the bisection above every profile's heap; the build's heap size
changes nothing else). The 1 KiB steps are of free bytes (16-byte blocks), so the figure is in
the units of the profile's usable heap (``docs/budget.md``).

The run is not monotone in the heap size (a 16-byte-block heap fragments differently at each
size: on 4.4 a run can pass at N KiB and fail at N + 1), so the bisection's figure can land in
a hole. The scan (``budget_heap.clean_from``) starts at the board's heap (the usable heap plus
the stand-ins' share) and runs every KiB within ``--scan-window`` KiB under it and every
``--scan-step`` KiB under that, a failure met between strides refined KiB by KiB up to the
pass above it; ``--workers`` runs at a time (QEMU is one process per run). Its figure, "clean
from", is the lowest heap from which every run made up to the board's passed; with a step over
1 a hole narrower than the step under the window can be stepped over.
"""
import argparse
import ast
import json
import os
import re
import sys
import tempfile
from pathlib import Path

from tools import budget, budget_heap, budget_table, deploy
from tools.armsim import run as armsim_run

REPO = Path(__file__).resolve().parents[2]
BUILDS = Path(os.environ.get("ARMSIM_HEAP_BUILDS", "/work/build/armsim-heap"))
ROM_ADDR = 0x60000000           # mps2-an500 PSRAM (16 MiB): ROMFS image, then the USB sink
USB_ADDR = 0x60800000
USB_LEN = 0x00800000
KIB = 1024

GUEST = r'''
import gc, io, os, sys, uctypes, vfs
class _Usb(io.IOBase):
    def __init__(self):
        self.m = uctypes.bytearray_at(%(usb)d, %(usb_len)d)
        self.n = 0
    def write(self, d):
        n = len(d)
        self.m[self.n:self.n + n] = d
        self.n += n
        return n
    def close(self):
        pass
    def ioctl(self, r, a):
        return 0
class _Ctl:
    def mount(self, *a): pass
    def umount(self): pass
    def chdir(self, p): pass
    def getcwd(self): return ""
    def stat(self, p):
        return os.stat("/.ctl" + p)
    def open(self, p, mode):
        if p.lstrip("/") == "usb.bin":
            return _USB
        return open("/.ctl" + p, mode)
_USB = _Usb()
vfs.mount(vfs.VfsRom(uctypes.bytearray_at(%(rom)d, %(rom_len)d)), "/")
vfs.mount(_Ctl(), "/.stubs/ctl")
os.chdir("/")
sys.path[:] = ["", "/.stubs/p", "/.stubs/c", "/lib"]
gc.collect()
_free = %(free)d
_hold = None
if _free:
    _f = gc.mem_free()
    if _f < _free + 32:
        raise MemoryError("instrument heap %%d B free, %%d asked" %% (_f, _free))
    _hold = bytearray(_f - _free - 16)
    del _f
gc.collect()
print("PAW-FREE %%d %%d" %% (gc.mem_free(), gc.mem_alloc()))
import _paw
_paw.configure("/.stubs/ctl/control.json")
%(run_main)s
except Exception as e:
    print("PAW-TRACEBACK")
    sys.print_exception(e, sys.stdout)
    print("PAW-TRACEBACK-END")
    _paw.finish(e)
_code = None
gc.collect()
print("PAW-END-FREE %%d %%d" %% (gc.mem_free(), gc.mem_alloc()))
import micropython, binascii
micropython.mem_info()
print("PAW-USB %%d" %% _USB.n)
_m = memoryview(_USB.m)
for _i in range(0, _USB.n, 64):
    sys.stdout.write(binascii.hexlify(_m[_i:_i + 64]))
    sys.stdout.write("\n")
print("PAW-USB-END")
'''



def run_main_lines(boot=REPO / "tools" / "mpstubs" / "boot.py"):
    """The lines of ``tools/mpstubs/boot.py`` that run ``/main.py``, up to its ``SystemExit``
    handler: the instrument runs board code exactly as the unix-port budget does (the guest
    then reports other exceptions its own way)."""
    text = Path(boot).read_text()
    run = next(node for node in ast.parse(text).body if isinstance(node, ast.Try)
               and "exec(_code" in ast.get_source_segment(text, node))
    return "\n".join(text.splitlines()[run.lineno - 1:run.handlers[0].end_lineno])

def firmware(profile, builds=BUILDS):
    return Path(builds) / profile / "firmware.elf"


def available(profile="4.4", builds=BUILDS):
    """None when the instrument can run the heap scenario for ``profile``, else why not."""
    import shutil
    if shutil.which("qemu-system-arm") is None:
        return "qemu-system-arm not installed (tools/armsim/README.md)"
    if not firmware(profile, builds).is_file():
        return ("%s not built (tools/armsim/README.md, 'Heap builds')"
                % firmware(profile, builds))
    return None


def image(flash, profile, control, stubs, main=None):
    """The ROMFS image: the flash tree at /, the stand-ins at /.stubs/p and /.stubs/c (no ulab:
    the guest's is the real one), control.json at /.ctl."""
    from mpremote.romfs import VfsRomWriter

    w = VfsRomWriter()

    def tree(folder, skip=()):
        for entry in sorted(Path(folder).iterdir()):
            if entry.name in skip:
                continue
            if entry.is_dir():
                w.opendir(entry.name)
                tree(entry)
                w.closedir()
            else:
                data = entry.read_bytes()
                if main is not None and entry.name == "main.py" and folder == flash:
                    data = main.encode()
                w.mkfile(entry.name, data)
    tree(flash)
    w.opendir(".stubs")
    w.opendir("p")
    tree(Path(stubs) / profile)
    w.closedir()
    w.opendir("c")
    tree(Path(stubs) / "common", skip=("ulab",))
    w.closedir()
    w.closedir()
    w.opendir(".ctl")
    w.mkfile("control.json", json.dumps(control).encode())
    w.closedir()
    return w.finalise()


class GuestRun(budget_heap.Run):
    """A ``budget_heap.Run`` of the guest, with the guest's own heap figures."""

    def __init__(self, free, rc, report, traceback, messages, out):
        super().__init__(free, rc, report, traceback, messages)
        self.out = out
        m = re.search(r"PAW-FREE (\d+) (\d+)", out)
        self.free_at_start = int(m.group(1)) if m else None
        self.alloc_at_start = int(m.group(2)) if m else 0
        m = re.search(r"PAW-END-FREE (\d+) (\d+)", out)
        self.free_at_end = (int(m.group(1)), int(m.group(2))) if m else None
        m = re.search(r"max free sz: (\d+)", out)
        self.max_free_blocks = int(m.group(1)) if m else None


def run_guest(elf, flash, profile, frames, facts, stubs, free=0, impact_blocks=20, main=None,
              leak_every=0, timeout=900):
    """One run of ``flash`` on the instrument with ``free`` bytes of heap (0: the build's)."""
    from tools.pawlink.decoder import Decoder

    control = {"frames": frames, "impact_blocks": impact_blocks, "leak_every": leak_every,
               "models": facts, "layout": None}
    rom = image(Path(flash), profile, control, stubs, main)
    if len(rom) >= USB_ADDR - ROM_ADDR:
        raise ValueError("armsim heap: ROMFS image of %d B overlaps the USB sink" % len(rom))
    with tempfile.NamedTemporaryFile(suffix=".romfs") as f:
        f.write(rom)
        f.flush()
        src = GUEST % {"usb": USB_ADDR, "usb_len": USB_LEN, "rom": ROM_ADDR,
                       "rom_len": len(rom), "free": free, "run_main": run_main_lines()}
        try:
            out = armsim_run.run(str(elf), src, images=[(f.name, ROM_ADDR)], timeout=timeout)
            rc = 0
        except armsim_run.GuestError as e:      # outside board code: the harness itself
            out, rc = str(e), 1
    report = None
    for line in out.splitlines():
        if line.startswith("PAW-REPORT "):
            report = json.loads(line[len("PAW-REPORT "):])
    tb = ""
    if "PAW-TRACEBACK\n" in out:
        tb = out.split("PAW-TRACEBACK\n", 1)[1].split("PAW-TRACEBACK-END", 1)[0]
    messages = []
    if "PAW-USB-END" in out:
        hexed = out.split("PAW-USB ", 1)[1].split("PAW-USB-END", 1)[0].split("\n", 1)[1]
        data = bytes.fromhex("".join(hexed.split()))
        messages = Decoder().feed(data, final=True)
    elif rc == 0:
        rc = 1
        tb = tb or "armsim heap: no USB dump from the guest (%s)" % out[-300:]
    return GuestRun(free, rc, report, tb or (out if rc else ""), messages, out)


def min_free(elf, flash, profile, frames, facts, stubs, high, pool=None, **kw):
    """Smallest free heap (1 KiB steps, <= ``high``) with a clean run, and the run at ``high``."""
    def passes(run):
        return run.clean and (pool is None or run.report.get("pool") == pool)

    top = run_guest(elf, flash, profile, frames, facts, stubs, free=high, **kw)
    if not passes(top):
        return None, top
    need = budget_heap.bisect(lambda n: passes(run_guest(elf, flash, profile, frames, facts, stubs,
                                                    free=n, **kw)), 0, high // KIB)
    return need, top


def measure_profile(profile, flash, facts, stubs, frames=430, builds=BUILDS, log=None,
                    scan=True, window=budget_heap.MARGIN, step=1, workers=1):
    """The heap figures of one profile on the instrument (a dict; ``docs/budget.md``): the
    bisected peak, and with ``scan`` the lowest heap from which every KiB up to the board's
    runs clean (``budget_heap.clean_from`` from the board's heap: every KiB within ``window``
    bytes of it, every ``step`` KiB under that, ``workers`` runs at a time)."""
    elf = firmware(profile, builds)
    total = budget_table.limits(profile)["heap"]
    say = log or (lambda *a: None)
    every = max(1, frames // 50)
    say("profile %s: live heap run (gc.collect() + gc.mem_alloc() every %d frames) ..."
        % (profile, every))
    first = run_guest(elf, flash, profile, frames, facts, stubs, leak_every=every)
    if not first.clean:
        raise RuntimeError("armsim heap %s: the run fails in the build's whole heap: %s"
                           % (profile, first.failure()))
    probe = budget_heap.probe_flash(Path(flash).parent / ("probe-" + profile),
                               first.report.get("stubs", []))
    probe_main = (probe / "main.py").read_text()
    probe_run = run_guest(elf, flash, profile, 2, facts, stubs, main=probe_main, leak_every=1)
    say("profile %s: stand-ins alone ..." % profile)
    stub_need, _ = min_free(elf, flash, profile, 2, facts, stubs, 64 * KIB, main=probe_main)
    if stub_need is None:
        raise RuntimeError("armsim heap %s: the stand-ins alone do not run in 64 KiB" % profile)
    # the run cannot pass with less free heap than its largest live heap: bisect above that
    lo = max(stub_need // KIB, (max(first.report["leak"]) - first.alloc_at_start) // KIB - 1)
    stride = 16
    pool = first.report.get("pool", {})
    while True:
        hi = lo + stride
        say("profile %s: run with %d KiB free ..." % (profile, hi))
        top = run_guest(elf, flash, profile, frames, facts, stubs, free=hi * KIB)
        if top.clean and top.report.get("pool") == pool:
            break
        say("profile %s: %d KiB free: %s" % (profile, hi, top.failure() if not top.clean
                                             else "weights went to the pool"))
        if hi * KIB > 2 * total + stub_need:
            raise RuntimeError("armsim heap %s: the run fails with %d KiB free: %s"
                               % (profile, hi, top.failure()))
        lo, stride = hi, 2 * stride
    runs = {hi * KIB: top}

    def clean_at(n):        # every run made is kept: the scan reuses the bisection's
        if n not in runs:
            run = runs[n] = run_guest(elf, flash, profile, frames, facts, stubs, free=n)
            if not run.clean:
                say("profile %s: %d KiB free: %s" % (profile, n // KIB, run.failure()))
        return runs[n].clean and runs[n].report.get("pool") == pool

    say("profile %s: bisecting %d..%d KiB ..." % (profile, lo, hi))
    need = budget_heap.bisect(clean_at, lo, hi)
    shadow = top.report.get("fb_shadow", 0)
    peak = need - stub_need - shadow
    # the board's heap in free bytes of the guest: the usable heap, the stand-ins' own share
    # and their host-only pixels (the three the peak subtracts), to a whole KiB
    board = (total + stub_need + shadow) // KIB * KIB
    low = fail = None
    if scan:
        say("profile %s: scanning down from %d KiB (every KiB within %d KiB, every %d KiB "
            "under), %d runs at a time ..." % (profile, board // KIB, window // KIB, step,
                                               workers))
        low, fail = budget_heap.clean_from(clean_at, board, window, step, workers)
        if low is None:
            raise RuntimeError("armsim heap %s: the run fails at the board's heap: %s"
                               % (profile, runs[board].failure()))
    live = max(first.report["leak"]) - max(probe_run.report["leak"] or [0])
    share = stub_need + shadow
    return {
        "profile": profile, "peak": peak, "usable": total, "need": need, "stand_ins": stub_need,
        "clean_from": None if low is None else low - share,
        "fails_at": None if fail is None else fail - share,
        "fails_with": None if fail is None
        else (runs[fail].failure() or "weights went to the pool"),
        "scan_window": window,
        "scan_step": step, "runs": len(runs),
        "fb_shadow": shadow, "live_max": live, "frames": top.report.get("frames"),
        "impacts": top.report.get("impacts"), "force_msgs": top.count("force"),
        "terrain_msgs": top.count("terrain"), "status_msgs": top.count("status"),
        "pool": pool, "largest_free_after_live_run": (first.max_free_blocks or 0) * 16,
        "firmware": str(elf)}


def stage(tmp, board=None, models=None):
    """The flash image, model facts and compiled stand-ins, as ``tools/budget.py`` makes them."""
    flash = Path(tmp) / "flash"
    deploy.stage(flash, board=board, models=models)
    facts = budget.model_facts(flash)
    note = budget.acceptable_terrain(flash)
    stubs = budget_heap.compile_stubs(Path(tmp) / "stubs")
    return flash, facts, stubs, note


def render(results):
    lines = ["| profile | clean from (instrument, 32-bit) | peak, bisected | usable | margin |"
             " largest live heap | stand-ins excluded |", "|---|---|---|---|---|---|---|"]
    for r in results:
        if r.get("clean_from") is None:
            scanned = "not scanned"
        else:
            scanned = "%s (every KiB%s up to the board's; %s)" % (
                budget_table.kb(r["clean_from"]),
                "" if r["scan_step"] == 1 else " within %s, every %d KiB under" % (
                    budget_table.kb(r["scan_window"]), r["scan_step"]),
                "nothing under it fails" if r["fails_at"] is None
                else "%s fails" % budget_table.kb(r["fails_at"]))
        figure = r["peak"] if r.get("clean_from") is None else r["clean_from"]
        lines.append("| %s | %s | %s | %s | %s | %s | %s |" % (
            r["profile"], scanned, budget_table.kb(r["peak"]), budget_table.kb(r["usable"]),
            budget_table.kb(r["usable"] - figure), budget_table.kb(r["live_max"]),
            budget_table.kb(r["stand_ins"] + r["fb_shadow"])))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.armsim.heap",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--board", default=str(REPO / "board"))
    ap.add_argument("--models", default=None)
    ap.add_argument("--frames", type=int, default=430)
    ap.add_argument("--profile", choices=budget_table.PROFILES, action="append")
    ap.add_argument("--builds", default=str(BUILDS), help="folder of <profile>/firmware.elf")
    ap.add_argument("--json", help="also write the figures to this file")
    ap.add_argument("--head", action="store_true",
                    help="measure the committed board/ and models/ (git HEAD), not the work tree")
    ap.add_argument("--no-scan", action="store_true",
                    help="the bisected peak only (no downward scan from the board's heap)")
    ap.add_argument("--scan-window", type=int, default=budget_heap.MARGIN // KIB,
                    help="KiB under the board's heap scanned at every KiB (default 16)")
    ap.add_argument("--scan-step", type=int, default=1,
                    help="KiB between the scan's runs under that window (default 1: every KiB, "
                    "about 60 runs on 4.4; more can step over a hole)")
    ap.add_argument("--workers", type=int, default=2, help="scan runs at a time (default 2)")
    a = ap.parse_args(argv)
    chosen = a.profile or list(budget_table.PROFILES)
    for p in chosen:
        why = available(p, a.builds)
        if why:
            print("armsim heap: %s" % why, file=sys.stderr)
            return 2
    results = []
    with tempfile.TemporaryDirectory(prefix="armsim-heap-") as tmp:
        if a.head:
            import subprocess
            subprocess.run("git -C %s archive HEAD board models | tar -x -C %s" % (REPO, tmp),
                           shell=True, check=True)
            a.board, a.models = str(Path(tmp) / "board"), str(Path(tmp) / "models")
        flash, facts, stubs, note = stage(tmp, a.board, a.models)
        if note:
            print("note: " + note)
        for p in chosen:
            r = measure_profile(p, flash, facts, stubs, a.frames, a.builds,
                                log=lambda m: print(m, file=sys.stderr), scan=not a.no_scan,
                                window=a.scan_window * KIB, step=a.scan_step,
                                workers=a.workers)
            results.append(r)
            print("profile %s: %speak %s (bisected) of %s usable (%d frames, %d impacts -> %d "
                  "force, %d terrain msgs; %d runs)" % (
                      p, "" if r["clean_from"] is None else "clean from %s%s, " % (
                          budget_table.kb(r["clean_from"]), "" if r["fails_at"] is None
                          else " (%s fails: %s)" % (budget_table.kb(r["fails_at"]),
                                                    r["fails_with"])),
                      budget_table.kb(r["peak"]), budget_table.kb(r["usable"]), r["frames"],
                      r["impacts"], r["force_msgs"], r["terrain_msgs"], r["runs"]))
    print(render(results))
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1))
    return 0 if all((r["peak"] if r["clean_from"] is None else r["clean_from"]) <= r["usable"]
                    for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())

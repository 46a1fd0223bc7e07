"""Deploy the firmware to a Nicla Vision running OpenMV: ``make deploy PORT=/dev/ttyACM0 [MPY=1]``.

Steps: check the device (OpenMV firmware, a version a profile supports, free flash in blocks),
copy the files that changed (``main.py``, ``lib/*`` (``.mpy`` from ``mpy-cross -march=armv7emsp``
with ``--mpy``; ``main.py`` stays source), the model sidecars and their model files) with the
real ``mpremote`` under ``.deploy/new/``, verify each by SHA-256 computed on the device, commit
with one rename and move them in place with ``finish_deploy`` from ``board/main.py`` (which the
next boot runs too), remove files of earlier deploys the new image does not carry, verify again,
hard-reset and print the device's hello message. Killed or failing anywhere, the device keeps
the old firmware or gets the new one, never a mix (docs/deploy.md).

The flash layout is ``docs/architecture.md``'s: ``main.py``, ``lib/<name>``, ``models/<task>.json``
and the model file each sidecar names, all relative to the flash root. Device paths are relative
because the flash root is the cwd on every supported release but is not the same absolute path:
the FAT is mounted at ``/`` on 4.4 (``src/omv/ports/stm32/main.c@v4.4.2``) and at ``/flash``
under a virtual root from 4.6 on (``scripts/libraries/_boot.py@v4.6.20``, ``@v5.0.0``, which
``os.chdir("/flash")``). For the same reason free space is ``os.statvfs(".")``: ``statvfs("/")``
of the virtual root is all zeros (``extmod/vfs.c``). :func:`stage` (``tools.flash``, the one
stager) writes that layout to a host folder; the emulator boots it and ``tools.budget``
measures it too.

The parts: ``tools.flash`` stages the image (``.mpy`` included), ``tools.deploy_device`` runs
mpremote and the device-side code, ``tools.deploy_hello`` asks the reset board for its hello;
this module holds the steps (check, plan, stage on the device, commit, verify) and the CLI.

``main.py`` runs only on the first soft reset after power-up on every supported release
(``exec_boot_script("main.py")`` under ``first_soft_reset`` in ``main.c@v4.4.2``,
``mp_exec_bootscript`` in ``main.c@v4.6.20``, ``pyexec_file_if_exists`` in
``ports/stm32/main.c@v5.0.0``): a soft reset (Ctrl-D) leaves the board at the REPL, so the
deploy ends with a hard reset (mpremote ``reset``: ``machine.reset()``). ``--resume`` skips
mpremote's soft reset on connect (needed for the unix-port virtual device, which exits on soft
reset; ``feasibility.md`` section 3) and then ends without the final reset.
"""
import argparse
import sys
import tempfile
from pathlib import Path

from tools.deploy_device import (COMMIT, HASH, MKDIRS, PROBE, RMTREE, STAGE, DeployError,
                                 Device, port_exists)
from tools.deploy_hello import hello, hello_request, read_hello
from tools.flash import (MPY_CROSS, REPO, TASKS, compile_mpy, model_source, mpy_refusal, sha256,
                         sidecars, stage)

# the deploy's parts, under the names callers and tests use (tools.budget: stage, compile_mpy)
__all__ = ["COMMIT", "HASH", "MKDIRS", "MPY_CROSS", "PROBE", "REPO", "RMTREE", "STAGE", "TASKS",
           "DeployError", "Device", "check_device", "compile_mpy", "deploy", "hello",
           "hello_request", "model_source", "port_exists", "read_hello", "sha256", "sidecars",
           "stage"]

#: Firmware each emulator profile covers, as (profile, first, last) (host_emulator/profiles.py,
#: docs/deploy.md): 4.4.0-4.4.2 (``tf``; regression takes array.array), 4.5.6-4.8.x (``ml``;
#: v4.8 is argued in docs/fidelity.md) and 5.0.x (``ml.Model`` without ``load_to_fb``).
SUPPORTED = (("4.4", (4, 4, 0), (4, 4, 2)), ("4.6", (4, 5, 6), (4, 8, 99)),
             ("5.0", (5, 0, 0), (5, 0, 99)))
#: Releases between or beyond the profiles, and why none covers them.
UNSUPPORTED = (((0, 0, 0), (4, 3, 99), "older than any profile"),
               ((4, 4, 3), (4, 5, 5), "4.4.3-4.5.5 changed tf.regression's input type and "
                "have neither the 4.4 tf nor the 4.5.6+ ml behaviour"),
               ((4, 9, 0), (4, 99, 99), "no 4.x release after 4.8 has been read"),
               ((5, 1, 0), (99, 99, 99), "newer than the newest profile (5.0)"))
MIN_FIRMWARE = SUPPORTED[0][1]


def finish_source(board=None):
    """The source of ``finish_deploy`` in ``board/main.py``: the device runs the very code its
    boot runs, so a deploy cut short is finished the same way by either."""
    import ast
    text = (Path(board or REPO / "board") / "main.py").read_text()
    for node in ast.parse(text).body:
        if isinstance(node, ast.FunctionDef) and node.name == "finish_deploy":
            return ast.get_source_segment(text, node)
    return None


def check_device(dev, sizes):
    """Raise DeployError unless the device runs a SUPPORTED OpenMV with room for files of
    ``sizes`` (bytes: an int or a list), counted in file-system blocks with a margin. Returns
    the probe (release, profile, cwd, block size, free blocks, the owned files)."""
    info = dev.eval_json(PROBE, what="probing the device")
    if info["impl"] != "micropython":
        raise DeployError("%s runs %s, not MicroPython" % (dev.port, info["impl"]))
    if info["omv"] is None:
        raise DeployError("%s runs MicroPython without the 'omv' module: not OpenMV firmware. "
                          "Flash OpenMV 4.4.2 or 4.6.x first (docs/deploy.md)" % dev.port)
    version = tuple(info["omv"])
    profile = profile_for(version)
    if profile is None:
        raise DeployError("%s runs OpenMV %s, which is not supported: %s. Supported: %s. Flash "
                          "a supported firmware first (docs/deploy.md)"
                          % (dev.port, _v(version), why_unsupported(version), supported_text()))
    info["profile"] = profile
    if info["free"] is not None:
        need = blocks_needed(sizes, info["bsize"])
        info["need_blocks"] = need
        if need > info["bfree"]:
            raise DeployError("the files need %d blocks of %d bytes (margin included) but the "
                              "device's flash has %d free; delete old files from it"
                              % (need, info["bsize"], info["bfree"]))
    return info


def check_mpy(files, info):
    """Raise DeployError, before anything is copied, for a staged .mpy the device would not
    import (``tools.flash.mpy_refusal`` against its ``sys.implementation._mpy``): the board
    would otherwise boot into an ImportError."""
    mpys = [(p, f) for p, f in files if p.endswith(".mpy")]
    if not mpys:
        return
    if info.get("mpy") is None:         # no MICROPY_PERSISTENT_CODE_LOAD: no .mpy imports
        raise DeployError("%s: OpenMV %s reports no sys.implementation._mpy, so it cannot "
                          "import .mpy files; deploy without MPY=1" % (mpys[0][0], _v(info["omv"])))
    for p, f in mpys:
        with open(f, "rb") as fh:
            why = mpy_refusal(fh.read(4), info["mpy"], sub_versioned=info["profile"] != "4.4")
        if why:
            raise DeployError("%s: OpenMV %s would refuse it: %s; deploy without MPY=1 (the "
                              "board compiles .py itself)" % (p, _v(info["omv"]), why))


def blocks_needed(sizes, bsize):
    """File-system blocks for files of ``sizes`` staged beside the old ones: each file rounded
    up to whole blocks, the staging folders and the commit list (a block each), and a margin
    of 5 % (at least 4 blocks) for directory entries."""
    sizes = [sizes] if isinstance(sizes, int) else list(sizes)
    data = sum(-(-int(n) // bsize) for n in sizes)
    folders = 5                     # .deploy, .deploy/new, .../lib, .../models, the commit list
    return data + folders + max(4, data // 20)


def profile_for(version):
    """The emulator profile covering OpenMV ``version`` (a tuple), or None."""
    for name, lo, hi in SUPPORTED:
        if lo <= tuple(version) <= hi:
            return name
    return None


def why_unsupported(version):
    for lo, hi, why in UNSUPPORTED:
        if lo <= tuple(version) <= hi:
            return why
    return "no profile covers it"


def supported_text():
    return ", ".join("%s-%s (profile %s)" % (_v(lo), _x(hi), name) for name, lo, hi in SUPPORTED)


def _x(version):
    """``(4, 8, 99)`` -> ``4.8.x``: the last release of a range."""
    return "%d.%d.x" % version[:2] if version[2] == 99 else _v(version)


def _v(version):
    return ".".join(map(str, version))


def device_dirs(files):
    """Every folder the flash paths of ``files`` need, parents first."""
    out = set()
    for p, _ in files:
        parts = p.split("/")[:-1]
        for i in range(1, len(parts) + 1):
            out.add("/".join(parts[:i]))
    return sorted(out, key=lambda d: (d.count("/"), d))


def plan(files, on_device):
    """(changed, stale): the image files whose content the device does not have yet, and the
    device's owned files the image does not carry."""
    want = {p: sha256(f) for p, f in files}
    changed = [(p, f) for p, f in files if (on_device.get(p) or [None, None])[1] != want[p]]
    stale = sorted(p for p in on_device if p not in want)
    return want, changed, stale


def commit_text(changed, stale):
    """The commit list ``finish_deploy`` reads: ``main.py`` first, so that once any old file
    has been touched the board boots the new ``main.py``, which finishes the list."""
    paths = sorted((p for p, _ in changed), key=lambda p: (p != "main.py", p))
    lines = ["trace-paw-deploy 1"] + ["+ " + p for p in paths] + ["- " + p for p in stale]
    return "\n".join(lines) + "\n"


def deploy(port, mpy=False, resume=False, board=None, models=None, out=print):
    """Deploy to ``port``; return ``{flash path: sha256}`` read back from the device.

    Atomic at the level of the firmware: the files that changed are copied under
    ``.deploy/new/``, checked by SHA-256 on the device, then committed with one rename
    (``.deploy/commit``) and moved in place by ``finish_deploy`` (``board/main.py``), which the
    next boot also runs. Killed or failing at any point, the device holds the old firmware or
    the new one, never a mix (docs/deploy.md)."""
    if not port:
        raise DeployError("no port given: make deploy PORT=/dev/ttyACM0")
    if not port_exists(port):
        raise DeployError("%s does not exist: is the Nicla Vision plugged in (and is this the "
                          "right port? try 'python -m mpremote devs')" % port)
    dev = Device(port, resume=resume)
    finish = finish_source(board)
    if finish is None:              # a board of its own: the host still finishes the deploy
        out("warning: %s/main.py has no finish_deploy(): a deploy cut short after its commit "
            "is finished only by the next deploy" % (board or REPO / "board"))
        finish = finish_source()
    with tempfile.TemporaryDirectory() as tmp:
        files = stage(tmp, board=board, models=models, mpy=mpy)
        probe = dev.eval_json(PROBE, what="probing the device")
        if probe.get("pending"):        # an earlier deploy was committed: finish it first
            dev.run(["exec", finish + "\nfinish_deploy()\n"], what="finishing an earlier deploy")
            out("finished an earlier deploy that was cut short")
        if probe.get("staging") or probe.get("pending"):
            dev.run(["exec", RMTREE % ".deploy"], what="removing an abandoned deploy")
        on_device = dev.eval_json(PROBE, what="probing the device")["files"] if (
            probe.get("pending") or probe.get("staging")) else probe["files"]
        want, changed, stale = plan(files, on_device)
        info = check_device(dev, [Path(f).stat().st_size for _, f in changed])
        check_mpy(files, info)
        out("device: OpenMV %s (profile %s) on %s, flash at %s, %s bytes free; %d of %d files "
            "changed (%d bytes), %d to remove"
            % (_v(info["omv"]), info["profile"], port, info["cwd"], info["free"],
               len(changed), len(files), sum(Path(f).stat().st_size for _, f in changed),
               len(stale)))
        if changed or stale:
            _stage_and_commit(dev, changed, stale, want, Path(tmp))
            # the commit point: one rename of the checked list; then the moves, which the
            # board's next boot would also finish
            dev.run(["exec", "import os\nos.rename(%r, %r)\n" % (COMMIT + ".tmp", COMMIT)],
                    ["exec", finish + "\nfinish_deploy()\n"], ["exec", RMTREE % ".deploy"],
                    what="committing (the board finishes the deploy at its next boot)")
    got = dev.eval_json(HASH % sorted(set(want) | set(stale)), what="verifying the files")
    bad = [p for p in want if got.get(p) != want[p]]
    left = [p for p in stale if got.get(p) is not None]
    if bad or left:
        raise DeployError("after the deploy the device differs for %s" % ", ".join(bad + left))
    if stale:
        out("removed %d file(s) of an earlier deploy: %s" % (len(stale), ", ".join(stale)))
    out("verified %d files by sha256 on the device" % len(want))
    if not resume:
        dev.run(["reset"])          # hard reset: main.py runs only after power-up or a reset
        out(hello(port))
    return {p: got[p] for p in want}


def _stage_and_commit(dev, changed, stale, want, tmp):
    """Copy ``changed`` under STAGE with the commit list beside them, check them all by
    SHA-256. Until the commit nothing the board runs has been touched: any failure removes the
    staging folder and the old firmware stays as it was."""
    listing = tmp / "commit.txt"
    listing.write_text(commit_text(changed, stale))
    staged = [("%s/%s" % (STAGE, p), f) for p, f in changed] + [(COMMIT + ".tmp", listing)]
    try:
        cmds = [["exec", MKDIRS % device_dirs(staged)]]
        cmds += [["fs", "cp", str(f), ":" + p] for p, f in staged]
        dev.run(*cmds, what="copying the new files")
        got = dev.eval_json(HASH % [p for p, _ in staged], what="checking the copied files")
        bad = [p for p, f in staged if got.get(p) != sha256(f)]
        if bad:
            raise DeployError("hash mismatch on the device for %s" % ", ".join(bad))
    except DeployError as e:
        try:
            dev.run(["exec", RMTREE % ".deploy"], what="cleaning up")
            kept = "; nothing was changed, the device keeps its previous firmware"
        except DeployError:
            kept = "; the device keeps its previous firmware (a .deploy folder is left)"
        raise DeployError(str(e) + kept) from None


def main(argv=None):
    from tools.pawlink.cli import run_command

    ap = argparse.ArgumentParser(prog="python -m tools.deploy", description=__doc__.split("\n")[0])
    ap.add_argument("--port", required=True, help="serial port of the board, e.g. /dev/ttyACM0")
    ap.add_argument("--mpy", action="store_true", help="copy lib/ as .mpy (mpy-cross armv7emsp)")
    ap.add_argument("--resume", action="store_true",
                    help="do not soft-reset on connect or at the end (virtual device)")
    args = ap.parse_args(argv)

    def work():
        deploy(args.port, mpy=args.mpy, resume=args.resume)

    return run_command(work, [(DeployError, 2, "deploy: error: %s")])


if __name__ == "__main__":
    sys.exit(main())

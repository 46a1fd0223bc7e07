"""The tare's stillness threshold measured on the virtual walk (sidecar ``input.reference.still``).

    python -m tools.train.tare_still [--units 0-27] [--seeds 0-6] [--seconds 12]
                                     [--presets default,paper,paper-rig] [--after 12]
                                     [--measure proj|gain|plain] [--save | --load rows.npz]

A take of the force reference (docs/tare.md) admits a frame when its RMS difference to the
take's first frame (its *anchor*), over the frame at the model's resize and at the frame's
gain, is at most ``still`` DN (``rms_proj``: the residual off the projection on the anchor,
the firmware's since tare v3; ``rms`` the plain difference of tare v2, ``rms_gain`` the anchor
scaled to the frame's mean, both kept for comparison and judged with ``--measure``).
This measures that difference on the virtual walk the firmware sees: for each unit, camera
preset and walk seed, the frames of ``virtual:walk`` (``tools/virtual_paw/stimulus.py``: the
same gait, the same per-frame random streams ``default_rng([seed, 1, index])``, only the
camera's preset changed), shrunk to 60x40 by the board's own area resize
(``tools.train.tile_flow_data.shrink``: ``board/lib/force.py`` through ``host_emulator.boardlib``);
for every swing, the RMS of each later swing frame to the swing's first frame (*still* frames,
the force is zero) and of the first ``after`` frames from the next touchdown on (*loaded*
frames, with their true |F|). ``run`` returns both as arrays; ``summary`` says, for a threshold,
how many still frames it would reject and which loaded frames it would admit.
"""
import argparse
import sys

import numpy as np

from tools.train import tile_flow_data
from tools.virtual_paw.camera import Camera
from tools.virtual_paw.gait import FRAME_US, Gait
from tools.virtual_paw.seeding import Streams

PRESETS = ("default", "paper", "paper-rig")


def rms(a, b):
    """RMS difference (DN) of two uint8 frames of the same shape (the firmware's test)."""
    d = a.astype(np.int32) - b.astype(np.int32)
    return float(np.sqrt(np.mean(d * d)))


def rms_gain(a, b):
    """RMS difference (DN) of ``a`` to ``b`` scaled to ``a``'s mean level: the same test with
    the frame's exposure gain taken out (not the firmware's; measured for comparison)."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    d = a - b * (a.mean() / b.mean())
    return float(np.sqrt(np.mean(d * d)))


def rms_proj(a, b):
    """RMS (DN) of the frame ``a`` after the best gain on the anchor ``b``: the residual
    energy of ``d = a - b`` once its projection on ``b`` is removed, ``d.d - (d.b)**2 / b.b``,
    over the frame's pixels (the firmware's test since tare v3, ``take.Take.still``; here in
    float64, the board's float32 dots agree to well under 0.01 DN at 60x40)."""
    b = b.astype(np.float64).ravel()
    d = a.astype(np.float64).ravel() - b
    r = float(d @ d - (d @ b) ** 2 / (b @ b))
    return float(np.sqrt(max(r, 0.0) / d.size))


MEASURES = {"plain": (4, 4), "gain": (5, 6), "proj": (7, 8)}   # (still col, loaded col)


def walk(unit, seed, preset, seconds, after=12):
    """(still, loaded) of one walk: ``still`` rows (unit, seed, swing index, frames since the
    anchor, RMS DN, gain-matched RMS DN, log of the frame's mean over the anchor's, projected
    RMS DN) of swing frames after the first; ``loaded`` rows (unit, seed, swing index, frames
    since touchdown (0 = the first frame in stance), RMS DN, true |F| N, gain-matched RMS DN,
    log mean ratio, projected RMS DN)
    of the first ``after`` stance frames after each swing, each against that swing's
    anchor."""
    camera = Camera(unit, preset=preset)
    gait = Gait(seed)
    streams = Streams((int(seed), 1))
    n = int(seconds * 1e6 / FRAME_US)
    t = np.array([int(i * FRAME_US) for i in range(n)], np.float64)
    poses, stance = gait.pose(t)
    still, loaded = [], []
    i, swing = 0, 0
    while i < n:
        if stance[i] or i == 0:             # a swing counts from its first frame after stance
            i += 1
            continue
        first = i
        while i < n and not stance[i]:
            i += 1
        last = i                            # one past the swing's last frame
        idx = list(range(first, last)) + list(range(last, min(last + after, n)))
        frames = np.stack([camera.render(*poses[j], rng=streams.at(j)) for j in idx])
        small = tile_flow_data.shrink(frames)
        anchor = small[0]
        for k, j in enumerate(idx[1:], 1):
            r, g = rms(small[k], anchor), rms_gain(small[k], anchor)
            m = float(np.log(small[k].mean() / anchor.mean()))
            q = rms_proj(small[k], anchor)
            if j < last:
                still.append((unit, seed, swing, k, r, g, m, q))
            else:
                f = float(np.linalg.norm(poses[j, :3]))
                loaded.append((unit, seed, swing, j - last, r, f, g, m, q))
        swing += 1
    return np.array(still, np.float64).reshape(-1, 8), np.array(loaded, np.float64).reshape(-1, 9)


def run(units, seeds, presets, seconds, after=12, progress=True):
    """{preset: (still, loaded)} over ``units`` x ``seeds`` (rows as :func:`walk`'s)."""
    out = {}
    for preset in presets:
        s_rows, l_rows = [], []
        for u in units:
            for seed in seeds:
                s, ld = walk(u, seed, preset, seconds, after)
                s_rows.append(s)
                l_rows.append(ld)
            if progress:
                print("[tare-still] %s unit %d: still max %.2f DN so far"
                      % (preset, u, np.concatenate(s_rows)[:, 4].max()), file=sys.stderr,
                      flush=True)
        out[preset] = (np.concatenate(s_rows), np.concatenate(l_rows))
    return out


def admitted(loaded, still, col=8):
    """Loaded frames a threshold ``still`` lets into a take that runs into a touchdown: per
    swing, the frames from touchdown on up to the first one over ``still`` (the take waits
    there), by the measure in column ``col`` (8: the firmware's, projected). Returns their
    rows."""
    keep = []
    for key in {(r[0], r[1], r[2]) for r in loaded}:
        rows = loaded[(loaded[:, 0] == key[0]) & (loaded[:, 1] == key[1])
                      & (loaded[:, 2] == key[2])]
        rows = rows[np.argsort(rows[:, 3])]
        for r in rows:
            if r[col] > still:
                break
            keep.append(r)
    return np.array(keep, np.float64).reshape(-1, loaded.shape[1])


def summary(results, still, measure="proj"):
    """Markdown lines: per preset, the still frames' RMS by ``measure`` (``MEASURES``; max,
    99.9 %, median) and how many ``still`` rejects, and the loaded frames it admits (count,
    max |F|), with the |F| of the first loaded frame it rejects."""
    sc, lc = MEASURES[measure]
    lines = ["| preset | still frames | RMS median | 99.9 %% | max | rejected at %.1f | "
             "swings | loaded admitted | their max abs F (N) | min abs F rejected (N) |" % still,
             "|---|---|---|---|---|---|---|---|---|---|"]
    for preset, (s, ld) in results.items():
        adm = admitted(ld, still, lc)
        rej = ld[ld[:, lc] > still]
        swings = len({(r[0], r[1], r[2]) for r in ld})
        lines.append("| %s | %d | %.2f | %.2f | %.2f | %d | %d | %d | %s | %s |" % (
            preset, len(s), np.median(s[:, sc]), np.quantile(s[:, sc], 0.999), s[:, sc].max(),
            int(np.sum(s[:, sc] > still)), swings, len(adm),
            "%.1f" % adm[:, 5].max() if len(adm) else "-",
            "%.1f" % rej[:, 5].min() if len(rej) else "-"))
    return lines


def _range(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.train.tare_still",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--units", default="0-27")
    ap.add_argument("--seeds", default="0-6")
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--after", type=int, default=12)
    ap.add_argument("--still", type=float, default=None,
                    help="threshold to judge (default: the shipped sidecar's)")
    ap.add_argument("--measure", default="proj", choices=sorted(MEASURES),
                    help="the stillness measure judged (proj: the firmware's)")
    ap.add_argument("--load", default=None, help="judge the rows of this .npz (no walk)")
    ap.add_argument("--save", default=None, help="write the rows to this .npz")
    args = ap.parse_args(argv)
    presets = args.presets.split(",")
    for p in presets:
        if p not in PRESETS:
            ap.error("--presets: %r is not one of %s" % (p, ", ".join(PRESETS)))
    if args.load:
        z = np.load(args.load)
        res = {p: (z["%s_still" % p], z["%s_loaded" % p]) for p in presets}
    else:
        res = run(_range(args.units), _range(args.seeds), presets, args.seconds, args.after)
    if args.save:
        np.savez(args.save, **{"%s_%s" % (p, k): v for p, (s, ld) in res.items()
                               for k, v in (("still", s), ("loaded", ld))})
    still = args.still
    if still is None:
        still = tile_flow_data.spec()["reference"].get("still", 0.0)
    print("\n".join(summary(res, still, args.measure)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

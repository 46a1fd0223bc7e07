"""Device time per frame of the firmware with a tile-flow force model (board/lib/tile_flow.py).

    python -m tools.benchmarks.tile_flow [--seconds 10] [--profile 4.4 ...] [--tare-every 86]

Runs the whole firmware on the virtual walk (``tools/benchmarks/firmware.py`` ``frame_costs``)
with the force model of ``tests/data/tile_flow_force.tflite`` (the lk60 MLP's shape, 96-64-64-3,
fixed weights) under a tile-flow sidecar (``sidecar()``: 60x40 area, 6x8 tiles, margin 2, ridge
1e-3, reference of 8 frames) and the shipped terrain model, and classes each frame interval:
``impact``, ``collect``, ``status``, then ``prepare`` (the last reference frame: R and its
tile sums), ``taking`` (a take frame: the stillness check and one in-place sum, with the
features against the old reference), ``plain``. A take begins every ``--tare-every`` frames
(``TileFlowEstimator.tare``, as REQ_TARE does), so a walk of some seconds has take frames to
measure; the sidecar's ``input.reference.still`` is 255 DN, so every take frame is still.
Prints mean / max device ms per class, for the central and pessimistic cost sets (estimates
of the cost model, not board measurements).
"""
import argparse
import hashlib
import json
import os
import shutil
import tempfile

from tools.benchmarks import firmware as bench

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXTURE = os.path.join(REPO, "tests", "data", "tile_flow_force.tflite")
MARKED = (("prepare", "tile_flow", "TileFlow", "_prepare"),
          ("taking", "tile_flow", "TileFlow", "take"))
ORDER = ("plain", "taking", "prepare", "impact", "status", "collect")


def sidecar(model_bytes, frames=8):
    """The force sidecar of a tile-flow model file's bytes (docs/model_contract.md)."""
    return {
        "contract": 1, "task": "force", "model": "force.tflite",
        "sha256": hashlib.sha256(model_bytes).hexdigest(), "model_bytes": len(model_bytes),
        "input": {"kind": "tile_flow", "shape": [1, 96], "dtype": "float32",
                  "resize": {"method": "area", "width": 60, "height": 40},
                  "tile_flow": {"tiles": [6, 8], "margin": 2, "ridge": 0.001},
                  # still 255 DN: every frame of a take is still (the virtual walk's frames
                  # move in stance), so the takes come where the retare puts them
                  "reference": {"frames": frames, "still": 255}},
        "output": {"names": ["fx", "fy", "fz"], "units": "N",
                   "scaling": {"min": [-66.0, -92.0, 2.0], "max": [75.0, 80.0, 133.0]}},
        "provenance": {"note": "tests/data/make_tile_flow_model.py: fixed weights, not trained"},
    }


def stage_models(dest, model=FIXTURE, frames=8):
    """A models folder in ``dest``: the tile-flow force model and the shipped terrain model."""
    with open(model, "rb") as f:
        data = f.read()
    os.makedirs(dest, exist_ok=True)
    with open(os.path.join(dest, "force.tflite"), "wb") as f:
        f.write(data)
    with open(os.path.join(dest, "force.json"), "w") as f:
        json.dump(sidecar(data, frames), f)
    with open(os.path.join(REPO, "models", "terrain.json")) as f:
        terrain = json.load(f)
    shutil.copy(os.path.join(REPO, "models", "terrain.json"), dest)
    shutil.copy(os.path.join(REPO, "models", terrain["model"]), dest)
    return dest


def retare(every):
    """``setup`` for ``frame_costs``: the estimator retakes its reference every ``every``
    frames (after the first reference is complete), as the robot's REQ_TARE would."""
    def setup(board):
        est = board.module("tile_flow").TileFlowEstimator
        estimate = est.estimate

        def wrapped(self, img):
            self._n = getattr(self, "_n", 0) + 1
            if every and self._n % every == 0:
                self.tare()
            return estimate(self, img)
        est.estimate = wrapped
    return setup


def frame_costs(profile, seconds, costs="central", tare_every=86, seed=11):
    """``bench.frame_costs`` with the tile-flow model: (busy us, class, notes, dropped,
    audio dropped)."""
    with tempfile.TemporaryDirectory(prefix="paw-tf-models-") as tmp:
        models = stage_models(os.path.join(tmp, "models"))
        return bench.frame_costs(profile, seconds, costs, seed=seed, models=models,
                                 marked=MARKED, setup=retare(tare_every))


def rows(profiles, seconds, tare_every):
    out = []
    for profile in profiles:
        for costs in ("central", "pessimistic"):
            busy, kind, _, dropped, audio = frame_costs(profile, seconds, costs, tare_every)
            cells = {}
            for name in ORDER:
                b = busy[kind == name]
                cells[name] = (len(b), b.mean() / 1e3 if len(b) else float("nan"),
                               b.max() / 1e3 if len(b) else float("nan"))
            out.append((profile, costs, cells, dropped, audio))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--profile", action="append")
    ap.add_argument("--tare-every", type=int, default=86)
    a = ap.parse_args(argv)
    print("| profile | costs | " + " | ".join("%s n, mean / max (ms)" % n for n in ORDER)
          + " | dropped |")
    print("|---" * (len(ORDER) + 3) + "|")
    for profile, costs, cells, dropped, audio in rows(a.profile or bench.PROFILES, a.seconds,
                                                      a.tare_every):
        print("| %s | %s | %s | %d / %d |" % (profile, costs, " | ".join(
            "%d, %.2f / %.2f" % cells[n] for n in ORDER), dropped, audio))


if __name__ == "__main__":
    main()

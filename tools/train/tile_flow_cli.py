"""The command line of ``python -m tools.train tile-flow`` and of ``calibrate`` for a tile-flow
model (``tools/train/tile_flow_run.py`` does the work); every problem a ValueError whose text
is the one line the command prints."""
import os
import sys


def add_parser(sub):
    """The ``tile-flow`` subcommand's options."""
    f = sub.add_parser("tile-flow", help="train, export and measure the tile-flow force model "
                       "(sidecar input.kind tile_flow; tools/train/tile_flow_run.py)")
    f.add_argument("--models", required=True, help="folder for force.tflite + force.json")
    f.add_argument("--reports", default=os.path.join("build", "tileflow", "reports"))
    f.add_argument("--units", default="0-19,28-99,116-119", help="training units (set C')")
    f.add_argument("--pitch-units", default="",
                   help="N:LO-HI: N more training units (seeds 200..) with their lattice pitch "
                        "drawn again in LO..HI px (default none)")
    f.add_argument("--frames", type=int, default=400, help="frames kept per training unit")
    f.add_argument("--trajectory-frames", type=int, default=2400,
                   help="each training unit's trajectory, thinned evenly to --frames")
    f.add_argument("--camera", choices=("default", "paper"), default="paper",
                   help="virtual camera preset (tools/virtual_paw/camera.py PRESETS)")
    f.add_argument("--eval-units", default="20-27", help="units the training never sees")
    f.add_argument("--control-units", default="0,1,3,5,7,9,11,13",
                   help="training units measured on fresh trajectories (the denominator)")
    f.add_argument("--control-seed-offset", type=int, default=100)
    f.add_argument("--eval-frames", type=int, default=2000)
    f.add_argument("--finetune", default="100,400",
                   help="fine-tuning sizes N (replay recipe (b)); '' for none")
    f.add_argument("--tune-control", action="store_true",
                   help="also fine-tune the control units")
    f.add_argument("--replay", choices=("saved", "full"), default="saved",
                   help="replay frames of the fine-tuning: those written to force_replay.npz "
                        "(what calibrate uses) or every training frame")
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(command=None)


def check(a):
    """ValueError naming the option on a bad value."""
    from tools.train import tile_flow_data, tile_flow_run
    for flag in ("--units", "--eval-units", "--control-units"):
        if not tile_flow_run.parse_units(getattr(a, flag[2:].replace("-", "_")), flag):
            raise ValueError("%s: give at least one unit seed" % flag)
    tile_flow_run.parse_pitch_units(a.pitch_units)
    tile_flow_data.kept(a.trajectory_frames, a.frames)
    try:
        sizes = [int(s) for s in a.finetune.split(",") if s.strip()]
    except ValueError:
        raise ValueError("--finetune %s: not a frame count" % a.finetune) from None
    if a.frames < 150:
        raise ValueError("--frames %d: each unit needs at least 150 (3 time blocks of 50)"
                         % a.frames)
    if any(n < 20 or n + 120 > a.eval_frames for n in sizes):
        raise ValueError("--finetune %s: each N must be 20..%d (--eval-frames - 120)"
                         % (a.finetune, a.eval_frames - 120))


def run(a):
    from tools.train import tile_flow_data, tile_flow_run
    check(a)
    if a.command is None:
        a.command = "python -m tools.train " + " ".join(sys.argv[1:])
    m = tile_flow_run.run(a)
    print(tile_flow_run.render(m), end="")
    tile_flow_data.log("wrote %s/force.tflite, force.json, force_replay.npz and "
                       "%s/tile_flow.json (%.0f s)" % (a.models, a.reports, m["seconds"]["total"]))


def calibrate(a, ds):
    """(paths, figures) of ``calibrate`` on a tile-flow model (a per-axis gain, then replay
    recipe (b): ``calibrate.gain_then_replay``)."""
    from tools.train import tile_flow_run
    replay = a.replay or os.path.join(os.path.dirname(a.model), "force_replay.npz")
    if not os.path.isfile(replay):
        raise ValueError("--replay %s: no such file (a tile-flow model is calibrated with "
                         "replay of its training frames: force_replay.npz, written next to "
                         "the model by python -m tools.train tile-flow)" % replay)
    return tile_flow_run.calibrate_unit(a.model, ds, a.data, a.frames, a.out, a.seed, replay)

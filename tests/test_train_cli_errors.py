"""A malformed dataset stops `python -m tools.train` with the file and row, not a traceback."""
import os
import subprocess
import sys

import numpy as np

from tools.dataset import DatasetWriter
from tools.train.__main__ import main
from tests.helpers import edit_csv

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _dataset(root):
    rng = np.random.default_rng(0)
    with DatasetWriter(root, {"source": "rig", "unit_seed": 0}) as w:
        for i in range(3):
            w.add_frame(1000 + 23256 * i, rng.integers(0, 256, (160, 240), dtype=np.uint8),
                        1.0, 2.0, 30.0, 0.0, 0.0, 0.0)
        for terrain in ("gravel", "sand"):
            w.add_clip(terrain, rng.integers(-500, 500, 16000).astype(np.int16))
    return root



def _run(capsys, root, cmd="force"):
    rc = main([cmd, "--data", str(root), "--models", str(root) + "_models",
               "--reports", str(root) + "_reports"])
    err = capsys.readouterr().err
    return rc, err


def test_nan_force_names_file_row_and_field(tmp_path, capsys):
    root = _dataset(tmp_path / "d")
    edit_csv(root / "frames.csv", 2, "fz", "nan")
    rc, err = _run(capsys, root)
    assert rc == 2
    assert "frames.csv: row 2, field fz" in err and "Traceback" not in err
    assert not os.path.exists(str(root) + "_models")


def test_missing_frame_file_names_the_row(tmp_path, capsys):
    root = _dataset(tmp_path / "d")
    os.remove(root / "frames" / "000001.png")
    rc, err = _run(capsys, root, "terrain")
    assert rc == 2 and "frames.csv: row 2" in err and "000001.png" in err


def test_unknown_terrain_label_names_the_row(tmp_path, capsys):
    root = _dataset(tmp_path / "d")
    edit_csv(root / "clips.csv", 1, "terrain", "ice")
    rc, err = _run(capsys, root, "all")
    assert rc == 2 and "clips.csv: row 1, field terrain" in err and "'ice'" in err


def test_the_real_cli_prints_one_line_and_exits_2(tmp_path):
    root = _dataset(tmp_path / "d")
    edit_csv(root / "frames.csv", 3, "fx", "oops")
    p = subprocess.run([sys.executable, "-m", "tools.train", "force", "--data", str(root),
                        "--models", str(root) + "_models"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("error: bad dataset:")
    assert "row 3, field fx: not a number ('oops')" in p.stderr


def test_grid_and_calibrate_report_bad_datasets_too(tmp_path, capsys):
    root = _dataset(tmp_path / "d")
    os.remove(root / "manifest.json")
    assert main(["grid", "--data", str(root)]) == 2
    assert "manifest missing" in capsys.readouterr().err
    assert main(["calibrate", "--data", str(root), "--out", str(tmp_path / "o")]) == 2
    assert "manifest missing" in capsys.readouterr().err


# -- issue 12: a typo never generates 430 MB, models go only where asked, small data is named --

def test_a_missing_data_folder_is_refused_not_generated(tmp_path, capsys):
    rc = main(["force", "--data", str(tmp_path / "dtaa"), "--models", str(tmp_path / "m")])
    err = capsys.readouterr().err
    assert rc == 2 and err.strip() == ("error: --data %s: no such dataset directory (make data "
                                       "writes the virtual one; or pass --generate)"
                                       % (tmp_path / "dtaa"))
    assert not (tmp_path / "dtaa").exists() and not (tmp_path / "m").exists()
    assert main(["grid", "--data", str(tmp_path / "dtaa")]) == 2


def test_models_go_only_where_asked(tmp_path):
    root = _dataset(tmp_path / "d")
    for cmd in ("all", "force", "terrain", "export"):
        p = subprocess.run([sys.executable, "-m", "tools.train", cmd, "--data", str(root)]
                           + (["--task", "force"] if cmd == "export" else []),
                           cwd=REPO, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and "--models" in p.stderr and "required" in p.stderr, p.stderr


def test_too_few_frames_or_clips_is_one_line(tmp_path, capsys):
    root = _dataset(tmp_path / "d")
    rc, err = _run(capsys, root, "force")
    assert rc == 2 and err.strip() == ("error: %s: 3 frames; force training needs at least 150 "
                                       "(3 time blocks of 50)" % root)
    rc, err = _run(capsys, root, "terrain")
    assert rc == 2 and err.strip().startswith("error: %s: 1 gravel, 1 sand; terrain training "
                                              "needs at least 7 clips" % root)
    assert not os.path.exists(str(root) + "_models")


def test_the_feature_cache_is_keyed_by_content(tmp_path):
    """A frame or clip replaced in place (same size, same mtime) must not be served stale."""
    from tools.train import inputs
    root = _dataset(tmp_path / "d")
    keys = {what: inputs._cache_key(str(root), what, None) for what in ("image", "mfcc")}
    for rel in ("frames/000001.png", "clips/sand_0000.wav"):
        path = root / rel
        st = path.stat()
        data = bytearray(path.read_bytes())
        data[-8] ^= 0xFF                             # a different frame / clip, same size
        path.write_bytes(bytes(data))
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
        assert path.stat().st_size == st.st_size and path.stat().st_mtime_ns == st.st_mtime_ns
        for what, key in keys.items():
            new = inputs._cache_key(str(root), what, None)
            assert new != key, (rel, what)
            keys[what] = new

"""A dataset of several acoustics (``dataset --acoustics paper+default``, make train's terrain
dataset): each half's clips are a one-acoustics dataset's of the same seed, the manifest and the
clip rows say which is which, a bad name is one line; the training report of two runs (force on
one dataset, terrain on another) names each section's dataset and command."""
import json
import subprocess
import sys

import pytest

from tools.dataset_read import load
from tools.virtual_paw import microphone, provenance
from tools.virtual_paw.generate import generate

KW = dict(frames=3, clips_per_class=2, unit=1, seed=4, progress=False)
STATS = ("terrain", "onset", "snr_db", "strength")


def _clips(root):
    ds = load(root)
    return ds, [(c, (root / c["clip"]).read_bytes()) for c in ds.clips]


@pytest.mark.parametrize("order", [("default", "paper"), ("paper", "default")])
def test_each_half_is_the_one_acoustics_dataset_of_the_same_seed(tmp_path, order):
    """The clips of preset i of ``a+b`` are, byte for byte and row for row, those of a dataset
    made with that preset alone (each clip's stream is [seed, 2, terrain, k], whatever else
    the dataset holds); the frames and reference are the acoustics-free ones."""
    generate(tmp_path / "both", acoustics="+".join(order), **KW)
    for name in order:
        generate(tmp_path / name, acoustics=name, **KW)
    both, mixed = _clips(tmp_path / "both")
    assert len(mixed) == 2 * 12 == both.manifest["counts"]["clips"]
    for half, name in enumerate(order):
        _, alone = _clips(tmp_path / name)
        part = mixed[half * 12:(half + 1) * 12]
        assert [row["acoustics"] for row, _ in part] == [name] * 12
        assert [wav for _, wav in part] == [wav for _, wav in alone]
        assert [[row[k] for k in STATS] for row, _ in part] == \
               [[row[k] for k in STATS] for row, _ in alone]
        # the paper clips keep their recording patch; the default preset has one (-1)
        assert [row["patch"] for row, _ in part] == [row.get("patch", -1) for row, _ in alone]
    assert {row["patch"] for row, _ in mixed if row["acoustics"] == "default"} == {-1}
    for sub in ("frames", "reference"):
        a = sorted((tmp_path / "both" / sub).iterdir())
        b = sorted((tmp_path / order[0] / sub).iterdir())
        assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b] and a


def test_the_manifest_records_both_presets_and_their_values(tmp_path):
    generate(tmp_path / "d", acoustics="paper+default", **KW)
    prov = json.loads((tmp_path / "d" / "manifest.json").read_text())["provenance"]
    assert prov["acoustics"] == "paper+default" and "spread" not in prov
    assert prov["acoustics_presets"] == {
        n: dict(zip(("spread", "patches", "patch_octaves"), microphone.ACOUSTICS[n]))
        for n in ("paper", "default")}
    # make train's check before it reuses TDATA
    assert provenance.matches(tmp_path / "d", acoustics="paper+default")
    assert not provenance.matches(tmp_path / "d", acoustics="paper")
    assert not provenance.matches(tmp_path / "d", acoustics="default+paper")


def test_one_acoustics_datasets_are_as_before(tmp_path):
    """No acoustics column and no per-preset record for one preset (the shipped data's form)."""
    generate(tmp_path / "d", **KW)
    ds = load(tmp_path / "d")
    assert "acoustics" not in ds.clips[0] and "patch" not in ds.clips[0]
    assert "acoustics" not in ds.manifest["provenance"]
    assert ds.manifest["provenance"]["spread"] == microphone.SPREAD


@pytest.mark.parametrize("bad, says", [
    ("default+loud", "acoustics preset 'loud' of 'default+loud': not one of default, paper"),
    ("paper+paper", "acoustics 'paper+paper': a preset named twice"),
    ("paper+", "acoustics preset '' of 'paper+'"),
])
def test_a_bad_acoustics_name_is_one_line(tmp_path, bad, says):
    with pytest.raises(ValueError, match=says.replace("+", r"\+")):
        generate(tmp_path / "d", acoustics=bad, **KW)
    r = subprocess.run([sys.executable, "-m", "tools.virtual_paw", "dataset", "--out",
                        str(tmp_path / "e"), "--frames", "3", "--acoustics", bad],
                       capture_output=True, text=True)
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 2 and says in last and "Traceback" not in r.stderr
    assert not (tmp_path / "d").exists() and not (tmp_path / "e").exists()


def test_several_acoustics_refuse_the_explicit_settings(tmp_path):
    with pytest.raises(ValueError, match="sets spread"):
        generate(tmp_path / "d", acoustics="paper+default", spread=1.0, **KW)
    r = subprocess.run([sys.executable, "-m", "tools.virtual_paw", "dataset", "--out",
                        str(tmp_path / "e"), "--acoustics", "paper+default", "--patches", "2"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "--acoustics paper+default sets --spread, --patches and --patch-octaves itself" \
        in r.stderr


def test_the_report_names_each_sections_run(tmp_path):
    """make train's force run and terrain run write one report: each section with its own
    dataset and command; a run on another dataset is not compared with the previous one."""
    from tests.test_train_reports import _summary
    from tools.train import reports
    from tools.train.__main__ import _previous, _same_data
    s = _summary()
    force_run = {"dataset": dict(s["dataset"], acoustics="default"),
                 "command": "python -m tools.train force", "seconds": {"total": 500.0},
                 "host": "test"}
    terrain_data = {"root": "data/virtual-terrain", "unit": 0, "frames": 200, "clips": 564,
                    "acoustics": "paper+default"}
    s["runs"] = {"force": force_run,
                 "terrain": {"dataset": terrain_data, "command": "python -m tools.train terrain",
                             "seconds": {"data": 1.0, "total": 90.0}, "host": "test"}}
    s["terrain"]["acoustics"] = "paper+default"
    text = open(reports.write(s, str(tmp_path))).read()
    assert ("- Force, pixel model (`models/pixels/`): `data/virtual` (unit 0, 18,000 frames, "
            "282 clips), by `python -m tools.train force` in 500 s" in text)
    assert ("- Terrain (`models/terrain.*`): `data/virtual-terrain` (unit 0, 200 frames, 564 "
            "clips, acoustics paper+default), by `python -m tools.train terrain` in 90 s" in text)
    assert "acoustics paper+default: each terrain's clips once per preset" in text
    # an older summary (one dataset for every section) still says where its sections are from;
    # the terrain run on another dataset is not compared with it, the force section still is
    old = _summary()
    runs, compared = _previous(old, terrain_data, ("terrain",))
    assert runs == {t: {"dataset": old["dataset"]} for t in ("force", "terrain")}
    assert "terrain" not in compared and compared["force"] == old["force"]
    same = dict(old["dataset"], acoustics="default")
    assert _same_data(old["dataset"], same) and not _same_data(old["dataset"], terrain_data)
    assert _previous(old, same, ("terrain",))[1]["terrain"] == old["terrain"]
    # a summary with runs: they are kept, the other task's too
    assert _previous(s, same, ("force",))[0] == s["runs"]
    assert "force" in _previous(s, same, ("force",))[1]
    assert "force" not in _previous(s, terrain_data, ("force",))[1]

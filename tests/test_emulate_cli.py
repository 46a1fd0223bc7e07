"""``python -m tools.emulate``'s command line: a bad ``--stimulus`` is one line naming the
problem and exit 2 (as ``python -m host_emulator run``), never a traceback."""
import pytest

from tools import emulate

KNOWN_OPTIONS = "unit, seed, terrain, camera, acoustics"


@pytest.mark.parametrize("spec, says", [
    ("virtual:walk,bogus=1",
     "unknown option(s) bogus (known: %s)" % KNOWN_OPTIONS),
    ("virtual:walk,camera=nope",
     "unknown camera preset 'nope' (known: default, paper, paper-rig)"),
    ("virtual:walk,acoustics=nope",
     "unknown acoustics preset 'nope' (known: "),
    ("virtual:walk,seed",
     "option 'seed' is not NAME=VALUE"),
    ("nosuchsource:x",
     "unknown source 'nosuchsource'"),
])
@pytest.mark.parametrize("tare", [[], ["--tare"], ["--no-tare"]],
                         ids=["tare-default", "tare", "no-tare"])
def test_a_bad_stimulus_is_one_line_naming_it(capsys, tmp_path, spec, says, tare):
    code = emulate.main(["--stimulus", spec, "--seconds", "0.5", "--no-live",
                         "--png", str(tmp_path / "e.png")] + tare)
    out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in err and out == ""
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: stimulus %r: " % spec) and says in last, last
    assert not (tmp_path / "e.png").exists()

"""The virtual paw as an emulator stimulus source:
``virtual:walk[,unit=U,seed=S,terrain=NAME|mixed,camera=P,acoustics=P]`` (camera: a preset of
``tools.virtual_paw.camera.PRESETS``; acoustics: of ``tools.virtual_paw.microphone.ACOUSTICS``,
"paper" the calibrated acoustics; both "default" unless named), and
``virtual:stand[,unit=U,seed=S,fz=N,air=A,before=B,terrain=NAME,camera=P,acoustics=P]`` (the
robot standing on the paw after a tare in the air: ``tools/virtual_paw/stand.py``).

Registered with ``host_emulator.stimulus`` (the emulator imports no host tool by name): on
import of this module, and declared in the repository's ``pyproject.toml``
(``[tool.host_emulator.stimulus] virtual = "tools.virtual_paw.plugin:from_spec"``) so that
``--stimulus virtual:walk`` finds it.
"""
from host_emulator import stimulus
from host_emulator.stimulus import StimulusError

SCENARIOS = ("walk", "stand")
OPTIONS = ("unit", "seed", "terrain", "camera", "acoustics")
STAND_OPTIONS = OPTIONS + ("fz", "air", "before")      # virtual:stand's (stand.py)


def from_spec(arg, spec):
    """The source of ``virtual:ARG`` (``spec`` is the whole spec, for error messages)."""
    scenario, _, rest = arg.partition(",")
    if scenario not in SCENARIOS:
        raise StimulusError("stimulus %r: unknown virtual scenario %r (known: %s)"
                            % (spec, scenario, ", ".join(SCENARIOS)))
    opts = {key: stimulus.number(value) for key, value in stimulus.options(rest, spec).items()}
    known = STAND_OPTIONS if scenario == "stand" else OPTIONS
    unknown = set(opts) - set(known)
    if unknown:
        raise StimulusError("stimulus %r: unknown option(s) %s (known: %s)"
                            % (spec, ", ".join(sorted(unknown)), ", ".join(known)))
    for key in ("terrain", "camera", "acoustics"):
        if key in opts:
            opts[key] = str(opts[key])
    from tools.virtual_paw import camera, microphone
    for key, presets in (("camera", camera.PRESETS), ("acoustics", microphone.ACOUSTICS)):
        if opts.get(key, "default") not in presets:
            raise StimulusError("stimulus %r: unknown %s preset %r (known: %s)"
                                % (spec, key, opts[key], ", ".join(presets)))
    if scenario == "stand":
        from tools.virtual_paw import stand
        return stand.make(**stand.checked(opts, spec))
    from tools.virtual_paw.stimulus import make
    return make(**opts)


stimulus.register("virtual", from_spec)

"""Host-side plug-ins the emulator uses without naming them: the repository declares them.

The emulator imports no host tool (``docs/architecture.md``, "Layers"). Where a run needs one
(a stimulus source, the stager of a script's flash) the repository's ``pyproject.toml`` names it
under ``[tool.host_emulator.<section>]`` as ``KEY = "module:function"``; :func:`declared` reads a
section and :func:`load` imports what an entry names, the first time a run needs it.
"""

import importlib
import os
import tomllib

PYPROJECT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "pyproject.toml")


def declared(section, path=PYPROJECT, error=ValueError):
    """``{key: "module:function"}`` of ``[tool.host_emulator.<section>]`` in ``path`` (none
    when the file is absent); a file that is not TOML raises ``error`` naming it."""
    try:
        with open(path, "rb") as fh:
            table = tomllib.load(fh)
    except FileNotFoundError:
        return {}
    except tomllib.TOMLDecodeError as exc:
        raise error("%s: %s" % (path, exc)) from None
    return dict(table.get("tool", {}).get("host_emulator", {}).get(section, {}))


def load(target, section, what, error=ValueError):
    """Import the module of ``target`` (``"module:function"``) and return the function, or
    None when ``target`` names only a module (importing it is what registers). ``what`` names
    the need in the one-line ``error`` raised when the module cannot be imported."""
    module_name, _, function = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise error("%s needs %s (pyproject.toml [tool.host_emulator.%s]), which is not "
                    "importable (%s)" % (what, module_name, section, exc)) from None
    if not function:
        return None
    try:
        return getattr(module, function)
    except AttributeError:
        raise error("%s needs %s (pyproject.toml [tool.host_emulator.%s]), which %s does not "
                    "define" % (what, target, section, module_name)) from None

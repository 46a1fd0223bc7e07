"""Which flash a run boots: a folder given, the script's own folder, or one a stager writes.

The emulator reads the flash from a folder (``--flash DIR``, mounted where the profile's
``flash_mount`` says) and knows nothing of the repository around it. A script whose flash has
to be put together first (the repository's ``board/main.py``: firmware, ``lib/`` and the models
from elsewhere) has a *stager*, ``stager(dest)``, which writes the flash into the empty folder
``dest``; the run then boots ``dest/main.py``. Stagers are registered (:func:`register`) or
declared in the repository's ``pyproject.toml``::

    [tool.host_emulator.flash]
    "board/main.py" = "tools.flash:stage_for_emulator"     # script (relative) = module:function

which :func:`stager_for` imports the first time a run names that script without a flash.
"""

import contextlib
import os
import tempfile

from host_emulator import plugins

_STAGERS = {}           # real path of a script -> stager(dest)


class FlashError(OSError):
    """A flash that cannot be prepared; the message names the script or folder."""


def _key(script):
    return os.path.realpath(script)


def register(script, stager):
    """Boot ``script``, when a run gives no flash, from the folder ``stager(dest)`` writes."""
    _STAGERS[_key(script)] = stager


def declared(path=plugins.PYPROJECT):
    """``{real path of script: "module:function"}`` from ``[tool.host_emulator.flash]`` of
    ``path``; the scripts are relative to the folder of ``path``."""
    root = os.path.dirname(os.path.abspath(path))
    return {_key(os.path.join(root, script)): target for script, target in
            plugins.declared("flash", path, FlashError).items()}


def stager_for(script):
    """The stager of ``script`` (registered or declared), or None."""
    key = _key(script)
    if key not in _STAGERS:
        target = declared().get(key)
        if target is None:
            return None
        stager = plugins.load(target, "flash", "the flash of %s" % script, FlashError)
        if stager is None:
            raise FlashError("the flash of %s: %s names no function (module:function)"
                             % (script, target))
        register(script, stager)
    return _STAGERS[key]


@contextlib.contextmanager
def prepared(script=None, flash=None):
    """``(flash folder, script path)`` for a run; a staged flash lives as long as the block.

    ``flash`` given: that folder, and ``script`` (default its ``main.py``). Else a script with a
    stager boots from a fresh staged flash as its ``main.py``; any other script from its own
    folder."""
    if flash is not None:
        if not os.path.isdir(flash):
            raise FlashError("--flash %s: no such folder" % flash)
        script = script or os.path.join(flash, "main.py")
        if not os.path.isfile(script):
            raise FlashError("%s: no such script (the flash %s has no main.py)" % (script, flash)
                             if script == os.path.join(flash, "main.py") else
                             "%s: no such script" % script)
        yield flash, script
        return
    if script is None:
        raise FlashError("nothing to run: give a script or --flash DIR")
    stager = stager_for(script)
    if stager is None:
        yield os.path.dirname(os.path.abspath(script)), script
        return
    with tempfile.TemporaryDirectory(prefix="paw-flash-") as staged:
        try:
            stager(staged)
        except (OSError, RuntimeError, ValueError) as exc:     # a stager's input problem
            raise FlashError("staging the flash of %s: %s" % (script, exc)) from exc
        yield staged, os.path.join(staged, "main.py")

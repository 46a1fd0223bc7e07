"""`omv`: firmware identity (``openmv/openmv@v4.5.5:src/omv/modules/py_omv.c``).

``version_major/minor/patch`` are int attributes of the running profile (module ``__getattr__``,
so they follow the current device).
"""

from host_emulator import runtime

_BOARD_ID = "3A0046001851313433393531"


def __getattr__(name):
    version = runtime.device().profile.version
    index = {"version_major": 0, "version_minor": 1, "version_patch": 2}.get(name)
    if index is None:
        raise AttributeError("'module' object has no attribute '%s'" % name)
    return version[index]


def version_string():
    return runtime.device().profile.version_string


def arch():
    return "NICLAV H7 1024"


def board_type():
    return "NICLAV"


def board_id():
    return _BOARD_ID


def disable_fb(flag=None):
    state = runtime.device().state
    if flag is None:
        return state.get("fb_disabled", False)
    state["fb_disabled"] = bool(flag)
    return None

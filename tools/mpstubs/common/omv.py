"""Stand-in for OpenMV's ``omv`` module (``py_omv.c``): version attributes and board identity."""
import _profile

version_major, version_minor, version_patch = _profile.VERSION


def version_string():
    return "%d.%d.%d" % _profile.VERSION


def arch():
    return "NICLAV H7 1024"     # OMV_BOARD_ARCH, the same on every profile's board


def board_type():
    return "NICLAV"


def board_id():
    return "0" * 24


_fb_disabled = False


def disable_fb(flag=None):
    global _fb_disabled
    if flag is None:
        return _fb_disabled
    _fb_disabled = bool(flag)

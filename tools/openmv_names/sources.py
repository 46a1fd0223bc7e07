"""What each profile reads: the OpenMV tag, the MicroPython commit of its submodule, the
board's configuration files and sources; files of one commit of a bare mirror."""
import subprocess

MODULES = ("image", "sensor", "csi", "audio", "tf", "ml", "omv", "pyb", "machine", "time",
           "utime", "micro_speech")

# What each profile reads. ``mp`` is the MicroPython commit the tag's submodule points at
# (``git ls-tree TAG src/micropython`` / ``src/lib/micropython``); ``mp_fallback`` names a ref
# used when that commit is not in the mirror (recorded in the output as inferred).
# v4.x keeps the OpenMV tree under src/omv/ with omv_boardconfig.*; v5.0 moved it to the top
# with board_config.*. The Nicla's board folder is NICLAV up to v4.4, ARDUINO_NICLA_VISION on.
_NICLA = "ARDUINO_NICLA_VISION"
_V4_TREE = dict(omv_headers=("imlib_config.h", "omv_boardconfig.h", "ulab_config.h"),
                omv_mk="omv_boardconfig.mk",
                omv_src=("src/omv/modules", "src/omv/ports/stm32/modules"))
_MACHINE_PY = ["scripts/libraries/machine.py"]
PROFILES = {
    "4.4": dict(_V4_TREE, tag="v4.4.2", mp="887c134328f75d46215b85275af8eccbc46afd9d",
                omv_board="src/omv/boards/NICLAV", mp_board="ports/stm32/boards/NICLAV",
                omv_mpconfig=None, frozen={}),
    "4.6": dict(_V4_TREE, tag="v4.6.20", mp="827c2b859fa723fde55a6bb2efc9df4d64da71de",
                omv_board="src/omv/boards/" + _NICLA, mp_board="ports/stm32/boards/" + _NICLA,
                omv_mpconfig="src/omv/ports/stm32/omv_mpconfigport.h",
                frozen={"machine": _MACHINE_PY, "ml": ["scripts/libraries/ml/ml"]}),
    "5.0": dict(tag="v5.0.0", mp="d18a77e5d55664045e71a0c839695df07a96a6e1",
                mp_fallback="openmv-1.25.0",
                omv_board="boards/" + _NICLA, mp_board="ports/stm32/boards/" + _NICLA,
                omv_headers=("imlib_config.h", "board_config.h", "ulab_config.h"),
                omv_mk="board_config.mk", omv_mpconfig="ports/stm32/mp_config.h",
                omv_src=("modules", "ports/stm32/modules"),
                frozen={"machine": _MACHINE_PY,
                        "ml": ["scripts/libraries/ml/ml-%s/ml" % part for part in (
                            "core", "darknet", "edgeimpulse", "mediapipe", "ultralytics")]}),
}

# MicroPython sources that define modules and classes board code uses
MP_SOURCES = ("ports/stm32", "extmod", "py/modmicropython.c", "py/modgc.c")


class GitTree:
    """Files of one commit of a bare mirror."""

    def __init__(self, repo, ref):
        self.repo, self.ref = repo, ref
        self._files = None
        self._cache = {}

    def files(self):
        if self._files is None:
            out = subprocess.run(["git", "-C", self.repo, "ls-tree", "-r", "--name-only",
                                  self.ref], check=True, capture_output=True, text=True).stdout
            self._files = set(out.split("\n")) - {""}
        return self._files

    def exists(self, path):
        return path in self.files()

    def read(self, path):
        if path not in self._cache:
            self._cache[path] = subprocess.run(
                ["git", "-C", self.repo, "show", "%s:%s" % (self.ref, path)], check=True,
                capture_output=True).stdout.decode("utf-8", "replace")
        return self._cache[path]

    def listdir(self, folder, ext):
        prefix = folder.rstrip("/") + "/"
        return sorted(f for f in self.files()
                      if f.startswith(prefix) and "/" not in f[len(prefix):] and f.endswith(ext))


def has_commit(repo, ref):
    return subprocess.run(["git", "-C", repo, "cat-file", "-e", ref + "^{commit}"],
                          capture_output=True).returncode == 0


"""Derive the OpenMV/MicroPython API names of each firmware profile from the C sources.

``python -m tools.openmv_names --openmv MIRROR --micropython MIRROR
[--micropython-upstream MIRROR]``
writes ``host_emulator/openmv/names/<profile>.json``: for every module board code can import
(``image``, ``sensor``, ``csi``, ``audio``, ``tf``, ``ml``, ``omv``, ``pyb``, ``machine``,
``time``...) the names its globals table has at the tag the profile mirrors, and for every
class those modules define the names of its ``locals_dict`` table. Each name carries its kind:
``fun`` (a function or method object), ``type`` (a class; ``type:<module>.<Class>`` when its
table is known), ``int``, ``unavailable`` (``py_func_unavailable_obj``: the name exists and
raises when called), ``module``, ``obj`` (anything else).

How the tables are read: the board's configuration headers (``imlib_config.h``,
``omv_boardconfig.h``/``board_config.h``, MicroPython's ``mpconfigboard.h``,
``mpconfigport.h``, ``mpconfigboard_common.h``, ``py/mpconfig.h``) and the make variables
(``MICROPY_PY_X = 1`` in the board's ``.mk``, passed as ``-DMICROPY_PY_X=1`` by the Makefile)
are run through a small C preprocessor; each source file is then preprocessed with those
macros (``#if``/``#ifdef``/``#elif``, macros that expand to table rows, computed includes such
as ``MICROPY_PY_MACHINE_INCLUDEFILE``) and its ``mp_rom_map_elem_t`` tables are collected and
tied to modules (``MP_REGISTER_MODULE``/``MP_REGISTER_EXTENSIBLE_MODULE``) and types
(``MP_DEFINE_CONST_OBJ_TYPE`` or a ``mp_obj_type_t`` initialiser). Frozen Python modules that
extend a C module (``scripts/libraries/machine.py``, the ``ml`` package) are read with ``ast``.
An unknown macro in ``#if`` is 0, as in C. The names are facts about the release; no source
text is copied.

Modules: ``sources`` (what each profile reads, files of a bare mirror), ``cpp`` (the small C
preprocessor), ``tables`` (the ``mp_rom_map_elem_t`` tables, modules and types of the
preprocessed sources), ``frozen`` (names of frozen Python modules, read with ``ast``),
``extract`` (one profile's names), ``__main__`` (the command).
"""
from tools.openmv_names.extract import extract
from tools.openmv_names.sources import MODULES, PROFILES

__all__ = ["MODULES", "PROFILES", "extract"]

"""One profile's names: its configuration macros, then the tables of every source file
preprocessed with them, the frozen Python extensions, pin names and the ROMFS."""
import json
import os
import re

from tools.openmv_names.cpp import CPP
from tools.openmv_names.frozen import _python_classes, _python_names
from tools.openmv_names.sources import MP_SOURCES, MODULES, PROFILES, GitTree, has_commit
from tools.openmv_names.tables import Collected, _expand_rows, _kind_out


def _mk_defines(text):
    out = {}
    for line in text.split("\n"):
        m = re.match(r"\s*(MICROPY_\w+)\s*[:?]?=\s*(\d+)\s*$", line)
        if m:
            out[m.group(1)] = (None, m.group(2))
        for d in re.findall(r"-D(\w+)(?:=(\S+))?", line):
            out[d[0]] = (None, d[1] or "1")
    return out


def extract(profile, openmv_repo, mp_repo):
    cfg = PROFILES[profile]
    omv = GitTree(openmv_repo, cfg["tag"])
    mp_ref = cfg["mp"]
    inferred = None
    if not has_commit(mp_repo, mp_ref):
        inferred = ("MicroPython commit %s of the submodule is not in the mirror; read %s"
                    % (mp_ref[:9], cfg["mp_fallback"]))
        mp_ref = cfg["mp_fallback"]
    mp = GitTree(mp_repo, mp_ref)

    def resolve(name):
        base = os.path.basename(name)
        for tree, folder in ((mp, cfg["mp_board"]), (omv, cfg["omv_board"]), (mp, "ports/stm32"),
                             (mp, ""), (omv, os.path.dirname(cfg["omv_mpconfig"] or ""))):
            for cand in (os.path.join(folder, name), os.path.join(folder, base)):
                cand = cand.lstrip("/")
                if cand.endswith((".h", ".c")) and tree.exists(cand):
                    if cand.startswith("ports/stm32/") and cand.count("/") == 2 \
                            and cand.endswith(".h") and base not in (
                                "mpconfigport.h", "mpconfigboard_common.h", "mpconfigboard.h"):
                        continue        # port headers: declarations, no configuration
                    return tree, cand
        return None

    # configuration: make variables, OpenMV board headers, MicroPython config chain
    base = CPP(resolve=None)
    base.macros.update(_mk_defines(omv.read(os.path.join(cfg["omv_board"], cfg["omv_mk"]))))
    if mp.exists(cfg["mp_board"] + "/mpconfigboard.mk"):
        base.macros.update(_mk_defines(mp.read(cfg["mp_board"] + "/mpconfigboard.mk")))
    for key in ("STM32H7", "STM32H747xx", "CORE_CM7", "USE_USB_HS"):
        base.macros.setdefault(key, (None, "1"))
    if "MICROPY_PY_ULAB" in base.macros:
        base.macros["MODULE_ULAB_ENABLED"] = (None, "1")
    for header in cfg["omv_headers"]:
        path = os.path.join(cfg["omv_board"], header)
        if omv.exists(path):
            base.run(omv.read(path), follow=False)
    base.resolve = resolve
    if cfg["omv_mpconfig"]:
        base.run(omv.read(cfg["omv_mpconfig"]))
    else:
        base.run(mp.read("ports/stm32/mpconfigport.h"))
    mpconfig = mp.read("py/mpconfig.h").replace("#include MP_CONFIGFILE", "").replace(
        "#include <mpconfigport.h>", "")
    base.run(mpconfig, follow=False)

    collected = Collected()
    sources = []
    for folder in cfg["omv_src"]:
        sources += [(omv, f) for f in omv.listdir(folder, ".c")]
    for entry in MP_SOURCES:
        if entry.endswith(".c"):
            sources.append((mp, entry))
        else:
            sources += [(mp, f) for f in mp.listdir(entry, ".c")]
    for tree, path in sources:
        cpp = base.copy()

        def resolve_source(name, _tree=tree):
            # computed includes of .c files (MICROPY_PY_*_INCLUDEFILE) and the OpenMV headers
            if name.endswith(".c"):
                for t in (_tree, mp):
                    if t.exists(name):
                        return t, name
                return None
            return resolve(name) if os.path.basename(name).startswith(
                ("mpconfig", "omv_boardconfig", "board_config", "imlib_config")) else None
        cpp.resolve = resolve_source
        text = tree.read(path)
        if "map_elem_t" not in text and "mp_obj_type_t" not in text \
                and "MP_DEFINE_CONST_OBJ_TYPE" not in text:
            continue
        lines = cpp.run(text)
        collected.feed(_expand_rows(cpp, "\n".join(lines)), path)

    # module aliases listed in configuration macros (1.19: MICROPY_PORT_BUILTIN_MODULE_WEAK_LINKS
    # maps ``machine`` to the module registered as ``umachine``)
    for macro, (params, body) in base.macros.items():
        if params is None and "MODULE" in macro and "MP_QSTR_" in body:
            for alias, sym in re.findall(r"MP_QSTR_(\w+)\s*\)\s*,\s*MP_ROM_PTR\s*\(\s*&\s*(\w+)",
                                         body):
                where, found = collected.lookup(collected.module_objs, None, sym)
                if found is not None:
                    collected.registered.setdefault(alias, (where, sym))
    modules, classes = {}, {}
    done_types = set()
    for name in MODULES:
        where, obj = collected.registered.get(name, (None, None))
        if obj is None:
            continue
        w, dict_sym = collected.lookup(collected.module_objs, where, obj)
        table = collected.dict_table(w, dict_sym) if dict_sym else None
        if table is None:
            continue
        rows = {}
        for key, kind in table.items():
            if key.startswith("__"):
                continue
            if kind.startswith("type:"):
                tw, qname, ctable = collected.type_table(w, kind[5:])
                if ctable is not None:
                    cls = "%s.%s" % (name, key)
                    classes[cls] = {k: _kind_out(v) for k, v in ctable.items()
                                    if not k.startswith("__")}
                    done_types.add((tw, kind[5:]))
                    kind = "type:" + cls
            rows[key] = _kind_out(kind)
        modules[name] = rows
    # classes reached only through return values (histogram, statistics, ...): types defined
    # in a module's own source file, named <module>.<qstr name>
    module_files = {collected.registered[m][0]: m for m in modules if m in collected.registered}
    for (where, type_sym), (qname, dict_sym) in collected.types.items():
        mod = module_files.get(where)
        if (where, type_sym) in done_types or dict_sym is None or mod is None:
            continue
        table = collected.dict_table(where, dict_sym)
        if table is not None:
            classes.setdefault("%s.%s" % (mod, qname), {
                k: _kind_out(v) for k, v in table.items() if not k.startswith("__")})
    # attrtuples (v5: statistics, percentile, blob... are tuples with named fields)
    for (where, name), fields in collected.fields.items():
        mod = module_files.get(where)
        if mod is not None:
            classes.setdefault("%s.%s" % (mod, name), {f: "field" for f in fields})
    # frozen Python extensions
    for name, paths in cfg["frozen"].items():
        for path in paths:
            pynames = _python_names(omv, path)
            rows = modules.setdefault(name, {})
            for key, kind in pynames.items():
                if kind == "star":
                    star = key[1:]
                    src = {"umachine": "machine", "uml": "ml"}.get(star, star)
                    rows.update({k: v for k, v in modules.get(src, {}).items()})
                else:
                    rows[key] = kind
            for cls, methods in _python_classes(omv, path, name).items():
                if cls.split(".", 1)[1] in pynames:
                    classes[cls] = methods
    if "utime" in modules and "time" not in modules:
        modules["time"] = dict(modules["utime"])
    # board pin names (pins.csv rows: board name, cpu pin; a leading '-' hides that name)
    pins = {"board": [], "cpu": []}
    csv = cfg["mp_board"] + "/pins.csv"
    if mp.exists(csv):
        for line in mp.read(csv).split("\n"):
            parts = [p.strip() for p in line.split(",")]
            if len(parts) >= 2 and parts[0] and parts[1]:
                if not parts[0].startswith("-"):
                    pins["board"].append(parts[0])
                if not parts[1].startswith("-"):
                    pins["cpu"].append(parts[1])
    # ROMFS (v5.x): the files the firmware image mounts at /rom for this board
    romfs = None
    rom_cfg = os.path.join(cfg["omv_board"], "romfs_config.json")
    if omv.exists(rom_cfg):
        parts = json.loads(omv.read(rom_cfg)).values()
        romfs = sorted(os.path.basename(e["path"]) for part in parts
                       for e in part.get("entries", []))
    return {
        "profile": profile,
        "romfs": romfs,
        "pins": pins,
        "openmv": cfg["tag"],
        "micropython": mp_ref if inferred is None else cfg["mp"],
        "inferred": inferred,
        "modules": {k: dict(sorted(v.items())) for k, v in sorted(modules.items())},
        "classes": {k: dict(sorted(v.items())) for k, v in sorted(classes.items())},
    }

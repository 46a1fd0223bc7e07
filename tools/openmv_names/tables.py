"""The ``mp_rom_map_elem_t`` tables of preprocessed sources, tied to the modules
(``MP_REGISTER_MODULE``) and types (``MP_DEFINE_CONST_OBJ_TYPE`` or an ``mp_obj_type_t``
initialiser) they belong to; each name with its kind."""
import re

from tools.openmv_names.cpp import _IDENT

_TABLE = re.compile(r"mp_(?:rom_)?map_elem_t\s+(\w+)\s*\[\s*\]\s*=\s*\{(.*?)\n\s*\}\s*;", re.S)
_ENTRY = re.compile(r"\{\s*MP_(?:ROM|OBJ_NEW)_QSTR\s*\(\s*MP_QSTR_(\w+)\s*\)\s*,\s*([^{}]*?)\}")
_DICT = re.compile(r"MP_DEFINE_CONST_DICT\s*\(\s*(\w+)\s*,\s*(\w+)\s*\)")
_MODULE_OBJ = re.compile(r"mp_obj_module_t\s+(\w+)\s*=\s*\{[^;]*?"
                         r"\.globals\s*=\s*\([^)]*\)\s*&\s*(\w+)", re.S)
_REGISTER = re.compile(r"MP_REGISTER_(?:EXTENSIBLE_)?MODULE\s*\(\s*MP_QSTR_(\w+)\s*,\s*(\w+)")
_TYPE_NEW = re.compile(r"MP_DEFINE_CONST_OBJ_TYPE\s*\(\s*(\w+)\s*,\s*MP_QSTR_(\w+)\s*,(.*?)\)\s*;",
                       re.S)
_FIELDS = re.compile(r"qstr\s+(\w+)_fields\s*\[\s*\]\s*=\s*\{(.*?)\}\s*;", re.S)
_TYPE_OLD = re.compile(r"mp_obj_type_t\s+(\w+)\s*=\s*\{(.*?)\}\s*;", re.S)


def _expand_rows(cpp, text):
    """Substitute object-like macros whose bodies are table rows (``*_EXTRA_GLOBALS``...)."""
    def sub(m):
        name = m.group(0)
        params_body = cpp.macros.get(name)
        if params_body and params_body[0] is None and "MP_QSTR_" in params_body[1]:
            return _expand_rows(cpp, params_body[1])
        return name
    return _IDENT.sub(sub, text)


def _kind(value):
    value = value.strip()
    if value.startswith("MP_ROM_INT") or value.startswith("MP_OBJ_NEW_SMALL_INT"):
        return "int"
    if "py_func_unavailable_obj" in value:
        return "unavailable"
    m = re.search(r"&\s*(\w+)", value)
    if m:
        sym = m.group(1)
        if sym.endswith("_type") or sym.startswith("mp_type_"):
            return "type:" + sym
        if sym.endswith("_module") or sym.startswith("mp_module_"):
            return "module:" + sym
        if sym.endswith("_obj"):
            return "fun"
        return "obj"
    if "MP_ROM_QSTR" in value or "MP_OBJ_NEW_QSTR" in value:
        return "str"
    if "MP_ROM_NONE" in value:
        return "obj"
    return "obj"


class Collected:
    """Tables, dicts, module objects and types of all sources, keyed by (file, symbol): most
    are ``static`` and reuse names (``globals_dict``...) from file to file."""

    def __init__(self):
        self.tables, self.dicts, self.module_objs, self.types = {}, {}, {}, {}
        self.registered = {}    # module name -> (file, module object)
        self.fields = {}        # (file, name) -> attrtuple field names (mp_obj_new_attrtuple)

    def feed(self, text, where):
        for m in _TABLE.finditer(text):
            rows = {}
            for e in _ENTRY.finditer(m.group(2)):
                rows[e.group(1)] = _kind(e.group(2))
            self.tables.setdefault((where, m.group(1)), {}).update(rows)
        for m in _DICT.finditer(text):
            self.dicts[(where, m.group(1))] = m.group(2)
        for m in _MODULE_OBJ.finditer(text):
            self.module_objs[(where, m.group(1))] = m.group(2)
        for m in _REGISTER.finditer(text):
            self.registered.setdefault(m.group(1), (where, m.group(2)))
        for m in _TYPE_NEW.finditer(text):
            d = re.search(r"locals_dict\s*,\s*&?\s*(\w+)", m.group(3))
            self.types[(where, m.group(1))] = (m.group(2), d.group(1) if d else None)
        for m in _FIELDS.finditer(text):
            self.fields[(where, m.group(1))] = re.findall(r"MP_QSTR_(\w+)", m.group(2))
        for m in _TYPE_OLD.finditer(text):
            n = re.search(r"\.name\s*=\s*MP_QSTR_(\w+)", m.group(2))
            d = re.search(r"\.locals_dict\s*=\s*\([^)]*\)\s*&\s*(\w+)", m.group(2))
            if n:
                self.types[(where, m.group(1))] = (n.group(1), d.group(1) if d else None)

    @staticmethod
    def lookup(table, where, sym):
        """``sym`` as seen from file ``where``: its own definition, else a global one."""
        if (where, sym) in table:
            return where, table[(where, sym)]
        for (w, s), value in table.items():
            if s == sym:
                return w, value
        return None, None

    def dict_table(self, where, dict_sym):
        w, table_sym = self.lookup(self.dicts, where, dict_sym)
        if table_sym is None:
            return None
        return self.lookup(self.tables, w, table_sym)[1]

    def type_table(self, where, type_sym):
        w, found = self.lookup(self.types, where, type_sym)
        if found is None:
            return None, None, None
        qname, dict_sym = found
        return w, qname, (self.dict_table(w, dict_sym) if dict_sym else None)



def _kind_out(kind):
    if kind.startswith("type:") and "." not in kind:
        return "type"
    if kind.startswith("module:"):
        return "module"
    return kind

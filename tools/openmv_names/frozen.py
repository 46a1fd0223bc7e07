"""Names of frozen Python modules that extend a C module (``scripts/libraries/machine.py``,
the ``ml`` package), read with ``ast``."""
import ast


def _python_names(tree, path, seen=None):
    """Top-level public names of a frozen module or package (``from X import *`` followed
    inside the same package)."""
    seen = seen or set()
    if path in seen:
        return {}
    seen.add(path)
    is_pkg = not path.endswith(".py")
    init = path + "/__init__.py" if is_pkg else path
    names = {}
    if not tree.exists(init) and not is_pkg:
        return names
    body = ast.parse(tree.read(init)).body if tree.exists(init) else []
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names[node.name] = "fun"
        elif isinstance(node, ast.ClassDef):
            names[node.name] = "pyclass"
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    names[t.id] = "obj"
        elif isinstance(node, ast.Import):
            for a in node.names:
                names[(a.asname or a.name).split(".")[0]] = "module"
        elif isinstance(node, ast.ImportFrom):
            for a in node.names:
                if a.name == "*":
                    if node.level == 1 and is_pkg:
                        sub = path + "/" + node.module.replace(".", "/")
                        target = sub + ".py" if tree.exists(sub + ".py") else sub
                        names.update(_python_names(tree, target, seen))
                    else:
                        names["*" + node.module] = "star"
                else:
                    names[a.asname or a.name] = "obj"
    if is_pkg:
        prefix = path + "/"
        for f in tree.files():
            if f.startswith(prefix) and f.endswith(".py") and f != init:
                rest = f[len(prefix):]
                top = rest.split("/")[0]
                top = top[:-3] if top.endswith(".py") else top
                if top != "__init__":
                    names.setdefault(top, "module")
    return {k: v for k, v in names.items() if not k.startswith("_") or k.startswith("*")}


def _python_classes(tree, path, module):
    """Methods of classes defined at the top of a frozen module: {module.Class: {name: kind}}."""
    files = [path] if path.endswith(".py") else sorted(
        f for f in tree.files() if f.startswith(path + "/") and f.endswith(".py"))
    out = {}
    for f in files:
        for node in ast.parse(tree.read(f)).body:
            if isinstance(node, ast.ClassDef):
                methods = {n.name: "fun" for n in node.body
                           if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
                           and not n.name.startswith("__")}
                out["%s.%s" % (module, node.name)] = methods
    return out

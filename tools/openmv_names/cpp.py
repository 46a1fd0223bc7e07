"""Enough of a C preprocessor for configuration headers and module tables: ``#if``/
``#ifdef``/``#elif``, object- and function-like macros, computed includes. An unknown macro in
``#if`` is 0, as in C."""
import re

_IDENT = re.compile(r"[A-Za-z_]\w*")


def _logical_lines(text):
    text = re.sub(r"/\*.*?\*/", lambda m: " " * 0 + "\n" * m.group(0).count("\n"), text,
                  flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    out, buf = [], ""
    for line in text.split("\n"):
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        out.append(buf + line)
        buf = ""
    if buf:
        out.append(buf)
    return out


class CPP:
    """Enough of cpp for configuration headers and module tables."""

    def __init__(self, macros=None, resolve=None):
        self.macros = dict(macros or {})      # name -> (params or None, body)
        self.resolve = resolve                # include name -> (tree, path) or None

    def copy(self):
        return CPP(self.macros, self.resolve)

    # expressions
    def _expand(self, text, depth=0):
        if depth > 30:
            return text

        def sub(m):
            name = m.group(0)
            if name not in self.macros:
                return name
            params, body = self.macros[name]
            if params is not None:
                return name             # function-like: handled below
            return "(" + self._expand(body, depth + 1) + ")" if body.strip() else ""
        text = _IDENT.sub(sub, text)
        # function-like macros: NAME(args)
        for name, (params, body) in self.macros.items():
            if params is None or name not in text:
                continue
            pattern = re.compile(r"\b%s\s*\(([^()]*)\)" % re.escape(name))
            while True:
                m = pattern.search(text)
                if not m:
                    break
                args = [a.strip() for a in m.group(1).split(",")] if m.group(1).strip() else []
                repl = body
                for p, a in zip(params, args):
                    repl = re.sub(r"\b%s\b" % re.escape(p), a, repl)
                text = text[:m.start()] + "(" + self._expand(repl, depth + 1) + ")" + text[m.end():]
        return text

    def eval(self, expr):
        expr = re.sub(r"\bdefined\s*\(\s*(\w+)\s*\)|\bdefined\s+(\w+)",
                      lambda m: "1" if (m.group(1) or m.group(2)) in self.macros else "0", expr)
        expr = self._expand(expr)
        expr = re.sub(r"\bdefined\s*\(\s*(\w+)\s*\)|\bdefined\s+(\w+)",
                      lambda m: "1" if (m.group(1) or m.group(2)) in self.macros else "0", expr)
        expr = re.sub(r"(\d+)[uUlL]+\b", r"\1", expr)
        expr = re.sub(r"'(.)'", lambda m: str(ord(m.group(1))), expr)
        expr = _IDENT.sub(lambda m: m.group(0) if m.group(0) in ("and", "or", "not") else "0",
                          expr)
        expr = expr.replace("&&", " and ").replace("||", " or ")
        expr = re.sub(r"!(?!=)", " not ", expr)
        expr = expr.replace("/", "//")
        expr = re.sub(r"\?", " if ", expr) if "?" in expr else expr
        try:
            return bool(eval(expr, {"__builtins__": {}}, {}))
        except Exception:
            return False                # unparseable: not taken (harsher: the name is absent)

    def define_line(self, rest):
        m = re.match(r"(\w+)(\(([^)]*)\))?\s*(.*)", rest)
        if not m:
            return
        params = None
        if m.group(2) is not None:
            params = [p.strip() for p in m.group(3).split(",") if p.strip()]
        self.macros[m.group(1)] = (params, m.group(4).strip())

    def run(self, text, on_include=None, follow=True):
        """Preprocess ``text``; returns the active non-directive lines (macros updated)."""
        active_lines = []
        stack = []                      # (taking, any_taken, parent_taking)
        taking = True
        for line in _logical_lines(text):
            s = line.strip()
            if s.startswith("#"):
                d = s[1:].strip()
                word = d.split(None, 1)[0] if d else ""
                rest = d[len(word):].strip()
                if word in ("if", "ifdef", "ifndef"):
                    if word == "if":
                        cond = taking and self.eval(rest)
                    elif word == "ifdef":
                        cond = taking and rest.split()[0] in self.macros
                    else:
                        cond = taking and rest.split()[0] not in self.macros
                    stack.append((taking, cond))
                    taking = cond
                elif word == "elif":
                    parent, done = stack[-1]
                    cond = parent and not done and self.eval(rest)
                    stack[-1] = (parent, done or cond)
                    taking = cond
                elif word == "else":
                    parent, done = stack[-1]
                    taking = parent and not done
                    stack[-1] = (parent, True)
                elif word == "endif":
                    if stack:
                        taking = stack.pop()[0]
                elif not taking:
                    continue
                elif word == "define":
                    self.define_line(rest)
                elif word == "undef":
                    self.macros.pop(rest.split()[0], None)
                elif word == "include" and follow:
                    target = rest
                    if not target.startswith(("\"", "<")) and _IDENT.match(target):
                        target = self.macros.get(target, (None, ""))[1]
                    name = target.strip().strip("\"<>")
                    found = self.resolve(name) if self.resolve else None
                    if found is not None:
                        tree, path = found
                        sub = self.run(tree.read(path), on_include, follow)
                        active_lines.extend(sub)
                continue
            if taking:
                active_lines.append(line)
        return active_lines


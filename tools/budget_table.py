"""The budget's one table (rows, verdicts per profile) and each profile's memory limits,
from host_emulator/profiles.py and the emulator's memory models (``tools/budget.py``)."""
from host_emulator import profiles as P
from host_emulator.runtime import FrameBufferModel, HeapModel

PROFILES = P.NAMES
KIB = 1024


def limits(profile):
    """The memory limits of a profile, from host_emulator/profiles.py and the memory models."""
    p = P.get(profile)
    pools = HeapModel.area_pools(p.heap_blocks)
    fb = FrameBufferModel.for_profile(p)
    return {"profile": p, "pools": pools, "heap": sum(pools), "largest": max(pools),
            "region": fb.region(), "pool": p.memory_pool_bytes is not None}


class Budget:
    """Rows of the one table, and whether any is over its limit."""

    def __init__(self):
        self.rows = []
        self.failed = []
        self.notes = []
        self.unserved = {}      # profile -> [why]

    def add(self, section, item, value, limit="", ok=True, note="", profile=None):
        self.rows.append((section, item, value, limit, "ok" if ok else "OVER", note))
        if not ok:
            self.failed.append("%s: %s %s (limit %s) %s" % (section, item, value, limit, note))
            for name in ([profile] if profile else PROFILES_ALL):
                self.unserved.setdefault(name, []).append(
                    "%s %s is %s, limit %s%s" % (section, item.split(", profile")[0], value,
                                                 limit, (": " + note) if note else ""))

    def render(self):
        head = ("check", "item", "value", "limit", "", "note")
        rows = [head] + [tuple(str(c) for c in r) for r in self.rows]
        width = [max(len(r[i]) for r in rows) for i in range(5)]
        lines = []
        for r in rows:
            lines.append("  ".join(r[i].ljust(width[i]) for i in range(5)) + "  " + r[5])
            if r is head:
                lines.append("-" * (sum(width) + 10))
        return "\n".join(lines)

    def verdicts(self, profiles):
        """One line per profile: which release it serves, or cannot serve and why."""
        out = []
        for name in profiles:
            p = P.get(name)
            why = self.unserved.get(name)
            if why:
                out.append("profile %s (%s): CANNOT SERVE: %s" % (name, p.mirrors, "; ".join(why)))
            else:
                out.append("profile %s (%s): served" % (name, p.mirrors))
        return out


PROFILES_ALL = PROFILES


def kb(n):
    return "%.1f kB" % (n / KIB)


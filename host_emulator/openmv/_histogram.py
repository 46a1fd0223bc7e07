"""``Image.get_histogram``/``get_statistics`` and the objects they return (``py_image.c``):
``histogram``, ``percentile`` and ``statistics``, with the 4.x methods or the v5.0 attrtuples."""

from host_emulator import runtime
from host_emulator.openmv import _imlib
from host_emulator.openmv._args import clip_roi, kw_int, openmv_tag, parse_thresholds, to_int
from host_emulator.openmv._pixfmt import BINARY, RGB565, pixels_of


def histogram_of(img, args, kwargs):
    """``py_image_get_histogram``: thresholds, invert, roi, bins/l_bins/a_bins/b_bins,
    difference (positional order thresholds, invert, roi)."""
    dev = runtime.device()
    thresholds = kwargs.get("thresholds", args[0] if len(args) > 0 else None)
    invert = bool(kw_int(args, 1, kwargs, "invert", False))
    roi = kwargs.get("roi", args[2] if len(args) > 2 else None)
    if kwargs.get("difference") is not None:
        raise NotImplementedError("image.Image.get_histogram(difference=) is not emulated; see "
                                  "docs/fidelity.md")
    x, y, w, h = clip_roi(img, roi)
    ts = parse_thresholds(thresholds) if thresholds is not None else []
    pix = pixels_of(img)[y:y + h, x:x + w]
    if img._fmt == RGB565:
        default = [101, 256, 256]
        keys = ["l_bins", "a_bins", "b_bins"]
    else:
        default = [2 if img._fmt == BINARY else 256]
        keys = ["l_bins"]
    base = kwargs.get("bins")
    counts = []
    for key, d in zip(keys, default):
        n = to_int(base) if base is not None else d
        if n < 2:
            raise OSError("bins must be >= 2")
        n = to_int(kwargs[key]) if key in kwargs else n
        if n < 2:
            raise OSError("%s must be >= 2" % key)
        counts.append(n)
    bins = _imlib.histogram(pix, img._fmt, ts, invert, counts)
    dev.charge(dev.cost.image(w * h))
    return histogram(img._fmt, bins)


_V5 = ("v5.0.0",)


class histogram:
    """``py_histogram_obj_t``: float bins per channel (L only for GRAYSCALE/BINARY)."""

    def __init__(self, fmt, bins):
        self._fmt = fmt
        self._bins = bins

    def __repr__(self):
        return "{\"l_bins\":%s, \"a_bins\":%s, \"b_bins\":%s}" % tuple(
            [float(v) for v in b] if b is not None else [] for b in (self._bins + [None, None])[:3])

    def bins(self):
        return [float(v) for v in self._bins[0]]

    l_bins = bins

    def a_bins(self):
        return [float(v) for v in self._bins[1]] if len(self._bins) > 1 else []

    def b_bins(self):
        return [float(v) for v in self._bins[2]] if len(self._bins) > 2 else []

    def _ranges(self):
        if self._fmt == RGB565:
            return [(0, 100), (-128, 127), (-128, 127)]
        return [(0, 1 if self._fmt == BINARY else 255)]

    def get_percentile(self, percentile):
        vals = [_imlib.percentile(b, lo, hi, float(percentile))
                for b, (lo, hi) in zip(self._bins, self._ranges())]
        vals += [0] * (3 - len(vals))
        return percentile_result(vals[0], vals[1], vals[2])

    def get_statistics(self):
        per = [_imlib.statistics(b, lo, hi) for b, (lo, hi) in zip(self._bins, self._ranges())]
        per += [(0,) * 8] * (3 - len(per))
        return statistics_result([v for ch in per for v in ch])

    statistics = get_statistics
    get_stats = get_statistics


class percentile_result:
    """``py_percentile_obj_t`` (4.x: value()/l_value()/a_value()/b_value() methods) or the v5.0
    attrtuple (``value``, ``l_value``... attributes, a 4-tuple)."""

    def __init__(self, lum, a, b):
        self._vals = (lum, lum, a, b)

    def __getattr__(self, name):
        fields = ("value", "l_value", "a_value", "b_value")
        if name in fields:
            v = self._vals[fields.index(name)]
            if openmv_tag() in _V5:
                return v
            return lambda: v
        raise AttributeError("'percentile' object has no attribute '%s'" % name)

    def __getitem__(self, i):
        return (self._vals if openmv_tag() in _V5 else self._vals[1:])[i]

    def __len__(self):
        return 4 if openmv_tag() in _V5 else 3


_STAT_FIELDS = ("mean", "median", "mode", "stdev", "min", "max", "lq", "uq")


class statistics_result:
    """``py_statistics_obj_t`` (4.x: mean()... l_mean()... methods, 24 items) or the v5.0
    attrtuple (32 fields: mean..uq then l_/a_/b_ of each)."""

    def __init__(self, vals):
        self._vals = tuple(vals)            # L8, A8, B8

    def _fields(self):
        names = list(_STAT_FIELDS) + ["l_" + f for f in _STAT_FIELDS] + \
            ["a_" + f for f in _STAT_FIELDS] + ["b_" + f for f in _STAT_FIELDS]
        return names

    def _tuple(self):
        return (self._vals[:8] + self._vals) if openmv_tag() in _V5 else self._vals

    def __getattr__(self, name):
        names = self._fields()
        if name in names:
            v = (self._vals[:8] + self._vals)[names.index(name)]
            if openmv_tag() in _V5:
                return v
            return lambda: v
        raise AttributeError("'statistics' object has no attribute '%s'" % name)

    def __getitem__(self, i):
        return self._tuple()[i]

    def __len__(self):
        return len(self._tuple())

    def __repr__(self):
        return "{%s}" % ", ".join('"%s":%d' % (n, v) for n, v in zip(self._fields()[8:],
                                                                   self._vals))

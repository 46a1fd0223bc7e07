"""One CSV row per message: type, seq, t_us, t_device_us, t_host, then the fields of every type.

Columns after the first five: ``fx, fy, fz`` (N); ``label, label_index, impact_t_us`` and one
``p_<class>`` per terrain class; the status fields by name (``fault_names`` joined by ``|``;
``reference`` (none, taking, ready, waiting; unknown for another code), ``tares``, both
empty before a tare);
``fw_version, profile, models`` (``name:hexdigest`` joined by ``|``); ``index, width, height``
for frames; ``first_sample_t_us, rate, n_samples`` for audio clips. Cells that do not apply to
a row's type are empty.
"""
import csv

from .protocol import P

BASE = ["type", "seq", "t_us", "t_device_us", "t_host"]


def columns(labels):
    return (BASE + list(P.FORCE_FIELDS) + ["label", "label_index", "impact_t_us"]
            + ["p_" + name for name in labels] + list(P.STATUS_FIELDS)
            + ["fault_text", "fault_names", "reference", "tares", "fw_version", "profile",
               "models", "index", "width", "height", "first_sample_t_us", "rate", "n_samples"])


def row(msg, labels):
    out = {"type": msg.kind, "seq": msg.seq, "t_us": msg.t_us, "t_device_us": msg.t_device_us,
           "t_host": "" if msg.t_host is None else "%.6f" % msg.t_host}
    f = msg.fields
    if msg.kind == "force":
        out.update(f)
    elif msg.kind == "terrain":
        out.update(label=f["label"], label_index=f["label_index"], impact_t_us=f["impact_t_us"])
        out.update(("p_" + name, p) for name, p in zip(labels, f["probs"]))
    elif msg.kind == "status":
        out.update((k, v) for k, v in f.items() if k != "fault_names")
        out["fault_names"] = "|".join(f["fault_names"])
    elif msg.kind == "hello":
        out.update(fw_version=f["fw_version"], profile=f["profile"],
                   models="|".join("%s:%s" % kv for kv in f["models"].items()))
    elif msg.kind == "frame":
        out.update(index=f["index"], width=f["width"], height=f["height"])
    elif msg.kind == "audio_clip":
        out.update(first_sample_t_us=f["first_sample_t_us"], rate=f["rate"],
                   n_samples=len(f["samples"]) // 2)
    return out


class CsvWriter:
    """Write message rows to ``path``; the p_<class> columns come from ``labels``."""

    def __init__(self, path, labels):
        self.labels = list(labels)
        self._fh = open(path, "w", newline="")
        self._writer = csv.DictWriter(self._fh, columns(self.labels), extrasaction="ignore")
        self._writer.writeheader()
        self.rows = 0

    def write(self, msg):
        if msg.kind in ("request", "unsupported"):
            return
        self._writer.writerow(row(msg, self.labels))
        self.rows += 1

    def flush(self):
        self._fh.flush()

    def close(self):
        self._fh.close()

"""The virtual paw against the paper: the calibration table of issue 14 (``make calibration``).

:func:`render` takes the ``metrics.json`` of one or more ``python -m tools.train all`` runs made
under the published protocol (``--split paper``: random frame split, 17,975-frame-sized dataset,
47 clips per terrain) and writes, row by row, the paper's figure, each run's figure, the
tolerance and whether the last run is within it. The targets and tolerances are issue 14's:

- force: the chosen structure's (#8) normalised validation MAE within +-25 % of 0.0147, the
  per-axis test MAE within +-25 % of 1.86 / 1.92 / 2.05 N, and the eight Table I structures in
  roughly the published order (here: Spearman rank correlation of the eight validation MAEs
  with the published ones >= 0.5);
- terrain: each of the nine Table II methods' CV mean within +-0.08 of the published one, and
  the network the best or within 0.03 of the best.
"""
import numpy as np

from tools.train.metrics import AXES, PUBLISHED_TEST_MAE_N
from tools.train.reports import PUBLISHED_TABLE_II

PAPER_VAL_NMAE = 0.0147         # Table I, row 8 (chosen)
REL_TOL = 0.25                  # force figures: +-25 % of the paper's
ORDER_MIN_RHO = 0.5             # Table I order: Spearman rank correlation at least this
TERRAIN_TOL = 0.08              # Table II CV means: +-0.08
NETWORK_MARGIN = 0.03           # the network best or within this of the best
NETWORK = "Neural network"


def _ranks(v):
    order = np.argsort(np.asarray(v, dtype=float), kind="stable")
    r = np.empty(len(v))
    r[order] = np.arange(len(v))
    return r


def spearman(a, b):
    """Spearman rank correlation of two equal-length sequences (no ties expected)."""
    ra, rb = _ranks(a), _ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = np.sqrt((ra ** 2).sum() * (rb ** 2).sum())
    return float((ra * rb).sum() / den) if den else float("nan")


def rows(m):
    """[(key, paper value text, measured value (float or None), tolerance text, ok (bool or None))]
    for one run's metrics ``m`` (None where the run lacks the figure)."""
    out = []
    f = m.get("force") or {}

    def rel(key, paper, value, what):
        ok = None if value is None else abs(value - paper) <= REL_TOL * paper
        out.append((key, what, paper, value,
                    "+-25 %% (%.4g..%.4g)" % (paper * (1 - REL_TOL), paper * (1 + REL_TOL)), ok))

    rel("val_nmae", PAPER_VAL_NMAE, f.get("val_nmae"),
        "force #8 (30x45, 16, 128): validation MAE, normalised")
    for a in AXES:
        test = f.get("test") or {}
        rel("mae_" + a, PUBLISHED_TEST_MAE_N[a], test.get("mae_" + a),
            "force #8: test MAE %s (N)" % a)
    table = f.get("table_i") or []
    if len(table) == 8:
        rho = spearman([r["published"][0] for r in table], [r["val_nmae"] for r in table])
        out.append(("order",
                    "Table I: order of the 8 structures (Spearman rho, published vs virtual)",
                    1.0, rho, ">= %.1f" % ORDER_MIN_RHO, bool(rho >= ORDER_MIN_RHO)))
    else:
        out.append(("order",
                    "Table I: order of the 8 structures (Spearman rho, published vs virtual)",
                    1.0, None, ">= %.1f" % ORDER_MIN_RHO, None))
    for r in table:
        out.append(("t1 " + r["structure"],
                    "Table I %s: validation MAE, normalised (for the order)" % r["structure"],
                    r["published"][0], r["val_nmae"], "-", None))
    methods = {r["name"]: r.get("cv_mean") for r in (m.get("terrain") or {}).get("methods") or []}
    for name, (_, cv, _) in PUBLISHED_TABLE_II.items():
        v = methods.get(name)
        ok = None if v is None or v != v else abs(v - cv) <= TERRAIN_TOL
        out.append(("t2 " + name, "Table II %s: CV mean" % name, cv, v, "+-%.2f" % TERRAIN_TOL, ok))
    known = {k: v for k, v in methods.items() if v is not None and v == v}
    if NETWORK in known:
        gap = max(known.values()) - known[NETWORK]
        out.append(("net", "Table II: best CV mean minus the network's", 0.0, gap,
                    "<= %.2f" % NETWORK_MARGIN, bool(gap <= NETWORK_MARGIN)))
    else:
        out.append(("net", "Table II: best CV mean minus the network's", 0.0, None,
                    "<= %.2f" % NETWORK_MARGIN, None))
    return out


def _fmt(v):
    if v is None:
        return "-"
    if v != v:
        return "nan"
    return "%.4f" % v if abs(v) < 0.1 and v != 0 else "%.3f" % v


def _protocol(m):
    f = m.get("force") or {}
    d = m.get("dataset") or {}
    split = (f.get("split") or {}).get("method", "blocks")
    text = "%s frames, %s clips, split %s" % (d.get("frames", "?"), d.get("clips", "?"),
                                               "as published (random)" if split == "paper"
                                               else "by time blocks")
    inp = f.get("table_i_inputs") or {}
    if inp.get("inputs") == "published":
        text += ("; Table I on the published input path (the camera's nearest 45x30, JPEG "
                 "quality %s, %s to each structure's size%s)"
                 % (inp.get("quality") or "none", inp.get("method", "bicubic"),
                    ", #8 as well" if inp.get("chosen")
                    else "; #8's own rows on the firmware's input path"))
    t = m.get("terrain") or {}
    if t.get("protocol") == "paper":
        text += ("; Table II under the published notebook's protocol, CV means over %d "
                 "random 80/20 split(s)" % t.get("splits", 1))
    return text


def render(runs):
    """(markdown text, every row of the last run within tolerance) for ``runs``, a list of
    (label, metrics dict); the last run is the one judged."""
    if not runs:
        raise ValueError("calibration table: no run to show")
    tables = [(label, rows(m)) for label, m in runs]
    last = tables[-1][1]
    judged = [r for r in last if r[5] is not None]
    ok = (bool(judged) and all(r[5] for r in judged)
          and len(judged) == sum(1 for r in last if r[4] != "-"))
    head = (["figure", "paper"] + [label for label, _ in runs]
            + ["tolerance", "%s within?" % runs[-1][0]])
    lines = ["# Calibration of the virtual paw against the paper", "",
             "Generated by `make calibration` (`python -m tools.train calibration-table`). "
             "Targets and tolerances from issue 14; paper figures from Vangen et al. 2023 "
             "(Tables I and II) and the published notebook (per-axis test MAE). A run is judged "
             "on its last column.", ""]
    for label, m in runs:
        lines.append("- **%s**: %s (%s)" % (label, _protocol(m), (m.get("host") or "")))
    lines += ["", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for i, r in enumerate(last):
        cells = [r[1], _fmt(r[2])]
        for _, t in tables:
            match = [x for x in t if x[0] == r[0]]
            cells.append(_fmt(match[0][3]) if match else "-")
        cells += [r[4], "-" if r[4] == "-"
                  else ("not run" if r[5] is None else ("yes" if r[5] else "**no**"))]
        lines.append("| " + " | ".join(cells) + " |")
    n_ok = sum(1 for r in judged if r[5])
    n_all = sum(1 for r in last if r[4] != "-")
    lines += ["", "%d of %d judged rows within tolerance for **%s**."
              % (n_ok, n_all, runs[-1][0]), ""]
    return "\n".join(lines), ok

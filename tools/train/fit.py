"""Training the force model on a split of the frames: the split (contiguous blocks or the
paper's random one), one configuration trained and scored, the ridge baseline."""
from tools.train import force
from tools.train.metrics import force_errors, normalised_mae
from tools.train.split import block_split, paper_split, runs

SPLIT = {"method": "blocks", "blocks": 40, "gap": 5}   # method "paper": the published random split
RECIPE = {"name": "default"}    # "paper": force.PAPER_RECIPE, the published training (--recipe)


def split(n, seed):
    if SPLIT["method"] == "paper":
        return paper_split(n, seed=12345 + seed)
    return block_split(n, n_blocks=SPLIT["blocks"], gap=SPLIT["gap"], seed=seed)


def train_force(x, y, parts, config=force.CHOSEN, seed=0, epochs=None, patience=None):
    """(model, scaler, figures) for one config trained with the recipe :data:`RECIPE` names
    (:data:`force.RECIPES`: default or the published one; ``epochs`` /
    ``patience`` override its cap and patience): validation normalised MAE, and errors in N on
    the test set, on each contiguous test block and on every 4th training frame (the gap
    between train and test tells over- from under-fitting)."""
    tr, va, te = parts
    scaler = force.LabelScaler.fit(y[tr])
    recipe = dict(force.RECIPES[RECIPE["name"]])
    if "l2" in recipe:
        config = dict(config, l2=recipe["l2"])
    recipe.update({k: v for k, v in (("epochs", epochs), ("patience", patience)) if v is not None})
    force.seed_everything(seed)
    model, hist = force.train(config, x[tr], scaler.transform(y[tr]), x[va],
                              scaler.transform(y[va]), recipe, desc=force.describe(config))
    span = scaler.hi - scaler.lo
    val = scaler.inverse(force.predict(model, x[va]))
    test = scaler.inverse(force.predict(model, x[te]))
    fit_i = tr[::4]
    figures = {
        "structure": force.describe(config), "config": _jsonable(config), "recipe": recipe,
        "params": force.n_params(config), "macs": force.macs(config),
        "est_us": force.estimated_us(config), "epochs": len(hist.history["loss"]),
        "val_nmae": float(normalised_mae(y[va], val, scaler.lo, scaler.hi).mean()),
        "val": force_errors(y[va], val, span),
        "test": force_errors(y[te], test, span),
        "train": force_errors(y[fit_i], scaler.inverse(force.predict(model, x[fit_i])), span),
        "test_blocks": block_errors(y[te], test, te, span) if SPLIT["method"] == "blocks" else [],
    }
    return model, scaler, figures


def block_errors(y_true, y_pred, index, span):
    """:func:`force_errors` of each contiguous run of ``index`` (sorted frame numbers), with
    its ``start``/``stop`` frame."""
    out, pos = [], 0
    for start, stop in runs(index):
        n = stop - start
        e = force_errors(y_true[pos:pos + n], y_pred[pos:pos + n], span)
        e.update(start=int(start), stop=int(stop))
        out.append(e)
        pos += n
    return out


def _jsonable(config):
    return {k: list(v) if isinstance(v, tuple) else v for k, v in config.items()}


def ridge(x, y, parts):
    from tools.train.force import ridge_baseline
    tr, va, te = parts
    scaler = force.LabelScaler.fit(y[tr])
    model, alpha = ridge_baseline(x[tr], scaler.transform(y[tr]), x[va], scaler.transform(y[va]))
    span = scaler.hi - scaler.lo

    def pred(i):
        return scaler.inverse(model.predict(x[i].reshape(len(i), -1)))

    test = pred(te)
    return {"alpha": alpha, "val": force_errors(y[va], pred(va), span),
            "test": force_errors(y[te], test, span),
            "test_blocks": block_errors(y[te], test, te, span)
            if SPLIT["method"] == "blocks" else []}

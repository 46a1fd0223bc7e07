"""Force from one camera frame: resize as the model contract says, infer, de-normalise.

    est = ForceEstimator(contract, model)
    fx, fy, fz = est.estimate(sensor.snapshot())
    est.tare()                  # REQ_TARE: a model with input.reference takes it anew
    est.reference_state()       # None, or protocol.REF_TAKING / REF_WAITING / REF_READY

``prepare(img, contract)`` is the one resize: the firmware uses it and the training pipeline
runs it on the host through ``host_emulator.boardlib``, so training inputs equal deployed
ones. Nearest neighbour is ``Image.scale`` with the default hint 0, in place in the frame
buffer (``py_image_scale`` in ``src/omv/modules/py_image.c``): ``x_size``/``y_size`` up to firmware
4.5.4, keyword-only ``x_scale``/``y_scale`` from 4.5.5 (``x_size`` removed). The model's own
image path then meets an image already at its input size, so its bilinear draw copies it.
"""
import image
import omv

_VERSION = (omv.version_major, omv.version_minor, omv.version_patch)
_HAS_SIZE = _VERSION < (4, 5, 5)


def prepare(img, contract):
    """Shrink ``img`` (grayscale) in place to the contract's input size; return the image."""
    resize = contract["input"]["resize"]
    return shrink(img, resize["width"], resize["height"], resize["method"] == "area")


def shrink(img, w, h, area=False):
    """Nearest-neighbour (or, with ``area``, OpenMV's area-average hint) resize of ``img`` in
    place to ``w`` x ``h``; return the image."""
    hint = image.AREA if area else 0
    if _HAS_SIZE:
        img = img.scale(x_size=w, y_size=h, hint=hint)
    else:
        img = img.scale(x_scale=w / img.width(), y_scale=h / img.height(), hint=hint)
    return check(img, w, h)


def check(img, w, h):
    """``img`` if it is ``w`` x ``h`` (the scale's float arithmetic decides), else raise."""
    if img.width() != w or img.height() != h:
        raise ValueError("force: resize gave %dx%d, wanted %dx%d"
                         % (img.width(), img.height(), w, h))
    return img


def estimator(contract, model):
    """The force estimator of a loaded model: ``ForceEstimator`` (pixels) or, for
    ``input.kind`` "tile_flow", ``tile_flow.TileFlowEstimator`` (imported only then)."""
    if contract["input"].get("kind") == "tile_flow":
        import tile_flow
        return tile_flow.TileFlowEstimator(contract, model)
    return ForceEstimator(contract, model)


class ForceEstimator:
    """Force in N from frames, for the model and contract of the force sidecar."""

    def __init__(self, contract, model):
        resize = contract["input"]["resize"]
        self.width = resize["width"]
        self.height = resize["height"]
        self.area = resize["method"] == "area"
        self.hint = image.AREA if self.area else 0
        self.checked = False    # the resized size, checked on the first frame (see estimate)
        self.model = model
        self.predict = model.predict_image     # bound once, not looked up per frame
        scaling = contract["output"]["scaling"]
        self.low = scaling["min"]
        self.span = [scaling["max"][i] - scaling["min"][i] for i in range(3)]
        self.out = [0.0, 0.0, 0.0]      # estimate()'s (fx, fy, fz) in N, reused
        spec = contract["input"].get("reference")     # sidecar: frames minus the unloaded sole
        self.reference = None
        if spec is not None:
            import reference    # only for such a model: no heap for it otherwise
            self.reference = reference.Reference(spec, self.width, self.height)

    def tare(self):
        """REQ_TARE: a take of the reference (``Reference.tare``: begin one, resume a waiting
        one; the old reference in use until it completes); False, and nothing changes, for a
        model without a reference."""
        if self.reference is None:
            return False
        self.reference.tare()
        return True

    def reference_ready(self):
        """None for a model without a reference, else whether one is in use with no take in
        progress."""
        if self.reference is None:
            return None
        return self.reference.ready()

    def reference_state(self):
        """None for a model without a reference, else the take's ``protocol.REF_TAKING`` /
        ``REF_WAITING`` / ``REF_READY``."""
        if self.reference is None:
            return None
        return self.reference.state()

    def estimate(self, img):
        """[fx, fy, fz] in N: ``self.out``, the same list every call (no allocation per
        frame; copy it to keep it)."""
        # attributes read where used, not held in locals: with ``img``, ``y`` and scale()'s
        # keyword call the state is 11 words, on the C stack (more would put it on the GC
        # heap every frame: docs/device_time.md "Call state on the heap")
        if _HAS_SIZE:       # scale() written out: one Python call less per frame
            img = img.scale(x_size=self.width, y_size=self.height, hint=self.hint)
        else:
            img = img.scale(x_scale=self.width / img.width(), y_scale=self.height / img.height(),
                            hint=self.hint)
        if not self.checked:    # once: the camera's frame size is set once, at open, and
            check(img, self.width, self.height)     # the same input size scales to the same
            self.checked = True                     # output size
        if self.reference is not None:
            self.reference.apply(img)
        y = self.predict(img)
        self.out[0] = y[0] * self.span[0] + self.low[0]    # no allocation per frame
        self.out[1] = y[1] * self.span[1] + self.low[1]
        self.out[2] = y[2] * self.span[2] + self.low[2]
        return self.out


"""One inference interface over both OpenMV generations.

``tf`` (firmware <= 4.5.5) and ``ml`` (4.5.6+) differ in loading, in how an image and a
vector reach the model, and in what comes back (``src/omv/modules/py_tf.c@v4.4.2``,
``py_ml.c@v4.6.20``, ``modules/py_ml.c@v5.0.0``; docs/fidelity.md):

- tf: ``tf.load(path, load_to_fb=True)``; image: ``model.classify(img)[0].output()`` (list);
  vector: ``tf.regression(model, array.array('f', v))`` on 4.4.0-4.4.2, whose length must be
  ``input_width`` (a ``[1, N]`` input maps to height 1, width N).
- ml: ``ml.Model(path, load_to_fb=True)`` up to 4.8.x, ``ml.Model(path)`` from 5.0.0 (no
  ``load_to_fb``: ``modules/py_ml.c@v5.0.0``); ``model.predict([x])`` with ``x`` an image, an
  ndarray of exactly ``model.input_shape[0]`` (same number of dimensions), or a callable
  ``x(buffer, shape, dtype)`` that fills the input tensor; returns a list of float ndarrays.

Images never go through ``ml``'s own image path: on v4.5.6-v4.7.x its float normalisation is
lost (``ml/preprocessing.py@v4.6.20`` rebinds a local, the tensor keeps raw 0..255; fixed in
v4.8.0), so the firmware writes ``pixel / 255`` into the tensor itself (:meth:`_fill`), which
gives the same input on every release. See docs/fidelity.md.

The generation is chosen from ``omv.version_*``; up to 4.8.x models are loaded to the frame
buffer so their weights do not take GC heap.
"""
import array

import omv
from ulab import numpy as np

import sidecar

VERSION = (omv.version_major, omv.version_minor, omv.version_patch)
GENERATION = "ml" if VERSION >= (4, 5, 6) else "tf"
LOAD_TO_FB = VERSION < (5, 0, 0)
PIXEL_SCALE = 1.0 / 255.0
# The releases this firmware is built and tested for (docs/fidelity.md): first, last.
RELEASES = (((4, 4, 0), (4, 4, 2)), ((4, 5, 6), (4, 8, 99)), ((5, 0, 0), (5, 0, 99)))


def release_problem(version=VERSION):
    """None on a supported OpenMV release, else a one-line text naming it (the supported ones
    are in docs/firmware.md; the status text has 60 characters)."""
    for first, last in RELEASES:
        if first <= version <= last:
            return None
    return "firmware: OpenMV %d.%d.%d unsupported" % version

if GENERATION == "ml":
    import ml
else:
    import tf


class ModelError(ValueError):
    pass


class Model:
    """A loaded model checked against its sidecar ``contract`` (hash, input size)."""

    def __init__(self, contract):
        path = contract["model_path"]
        name = path[path.rfind("/") + 1:]
        try:
            digest = sidecar.file_sha256(path)
        except OSError:
            raise ModelError("%s: missing" % name)
        if digest != contract["sha256"]:
            raise ModelError("%s: sha256 %s.. differs from sidecar" % (name, digest[:8]))
        self.sha256 = digest
        try:
            if GENERATION == "ml":
                if LOAD_TO_FB:
                    self.net = ml.Model(path, load_to_fb=True)
                else:
                    self.net = ml.Model(path)
                shape = self.net.input_shape[0]
            else:
                self.net = tf.load(path, load_to_fb=True)
                shape = (self.net.input_height(), self.net.input_width(),
                         self.net.input_channels())
        except (OSError, ValueError, RuntimeError, MemoryError) as e:
            raise ModelError("%s: load failed: %s" % (name, e))
        self.input_shape = shape
        size = 1
        for d in shape:
            size *= d
        want = 1
        for d in contract["input"]["shape"]:
            want *= d
        if size != want:
            raise ModelError("%s: input has %d values, sidecar says %d" % (name, size, want))
        self.input_size = size
        # tf.regression's input buffer, made once; only a vector model needs one (terrain,
        # a tile-flow force model)
        vector = GENERATION == "tf" and (contract["task"] == "terrain" or
                                         contract["input"].get("kind") == "tile_flow")
        self._vec = array.array("f", bytearray(4 * size)) if vector else None
        self._vnd = None                # vector_input()'s ndarray
        self._img = None
        self._inputs = [self._fill]     # made once: predict() gets the same list every frame

    def predict_image(self, img):
        """Outputs (a sequence of floats) for an image already at the model's input size."""
        if GENERATION == "ml":
            if img.width() * img.height() != self.input_size:
                raise ModelError("image %dx%d does not fill the %d model inputs"
                                 % (img.width(), img.height(), self.input_size))
            self._img = img
            try:
                return self.net.predict(self._inputs)[0].flatten()
            finally:
                self._img = None
        return self.net.classify(img)[0].output()

    def _fill(self, buf, shape, dtype):
        """ml input callable: the float32 tensor ``buf`` gets pixel / 255, as tf gives. The
        pixels go in by ``Image.to_ndarray`` (C, in place), the scaling by one in-place ulab
        multiply (docs/device_time.md: an element-wise ulab copy would cost ~1.2 ms)."""
        t = self._img.to_ndarray("f", buffer=buf)
        t *= PIXEL_SCALE

    def predict_vector(self, values):
        """Outputs (a sequence of floats) for a flat vector of ``input_size`` floats."""
        if GENERATION == "ml":
            x = np.array(values).reshape(self.input_shape)
            return self.net.predict([x])[0].flatten()
        v = self._vec
        for i in range(self.input_size):
            v[i] = values[i]
        return tf.regression(self.net, v)

    def vector_input(self):
        """The model's input as a flat float ndarray of ``input_size`` values, made once: the
        caller writes it in place and calls :meth:`predict_input` (nothing is copied in
        Python, nothing allocated for the input per call).

        - tf (4.4): a view (``np.frombuffer``) of the ``array('f')`` that ``tf.regression``
          reads: its length must be ``input_width`` and it reads the items with
          ``mp_binary_get_val_array`` into a C array on the stack (``py_tf_regression``,
          ``src/omv/modules/py_tf.c@v4.4.2``; floats are immediate objects with
          ``MICROPY_OBJ_REPR_C``, so no heap), the arena on fb_alloc, a new 3-float list out.
        - ml (4.6, 5.0): an ndarray of ``input_shape`` (ml checks ndim and every dimension,
          then reads ``len`` items densely into the tensor: ``py_ml_process_input``,
          ``src/omv/modules/py_ml.c@v4.6.20``, ``modules/py_ml.c@v5.0.0``); the list holding
          it is made once, but the frozen ``ml.Model.predict`` rebuilds it per call
          (``scripts/libraries/ml/ml/model.py@v4.6.20``,
          ``scripts/libraries/ml/ml-core/ml/model.py@v5.0.0``), and the outputs are new
          ndarrays in a new list."""
        if self._vnd is None:
            if GENERATION == "ml":
                x = np.zeros(tuple(self.input_shape))
                self._vinputs = [x]
                self._vnd = x.reshape((self.input_size,))
            else:
                if self._vec is None:
                    self._vec = array.array("f", bytearray(4 * self.input_size))
                self._vnd = np.frombuffer(self._vec, dtype=np.float)
        return self._vnd

    def predict_input(self):
        """Outputs (a sequence of floats) for the values in :meth:`vector_input`."""
        if GENERATION == "ml":
            return self.net.predict(self._vinputs)[0].flatten()
        return tf.regression(self.net, self._vec)

"""One inference interface over both OpenMV generations.

``tf`` (firmware <= 4.5.5) and ``ml`` (4.5.6+) differ in loading, in how an image and a
vector reach the model, and in what comes back (``../shared/research/openmv_api.md`` 4a, 4b):

- tf: ``tf.load(path, load_to_fb=True)``; image: ``model.classify(img)[0].output()`` (list);
  vector: ``tf.regression(model, array.array('f', v))`` on 4.4.0-4.4.2, whose length must be
  ``input_width`` (a ``[1, N]`` input maps to height 1, width N).
- ml: ``ml.Model(path, load_to_fb=True)``; ``model.predict([x])`` with ``x`` an image or an
  ndarray of exactly ``model.input_shape[0]``; returns a list of float ndarrays.

The generation is chosen from ``omv.version_*``; models are loaded to the frame buffer so
their weights do not take GC heap.
"""
import array

import omv
from ulab import numpy as np

import sidecar

VERSION = (omv.version_major, omv.version_minor, omv.version_patch)
GENERATION = "ml" if VERSION >= (4, 5, 6) else "tf"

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
                self.net = ml.Model(path, load_to_fb=True)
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
        # tf.regression's input buffer, made once; only a vector (terrain) model needs one
        vector = GENERATION == "tf" and contract["task"] == "terrain"
        self._vec = array.array("f", bytearray(4 * size)) if vector else None

    def predict_image(self, img):
        """Outputs (a sequence of floats) for an image already at the model's input size."""
        if GENERATION == "ml":
            return self.net.predict([img])[0].flatten()
        return self.net.classify(img)[0].output()

    def predict_vector(self, values):
        """Outputs (a sequence of floats) for a flat vector of ``input_size`` floats."""
        if GENERATION == "ml":
            x = np.array(values).reshape(self.input_shape)
            return self.net.predict([x])[0].flatten()
        v = self._vec
        for i in range(self.input_size):
            v[i] = values[i]
        return tf.regression(self.net, v)

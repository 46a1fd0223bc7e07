"""Write ``tests/data/tile_flow_force.tflite``: a tile-flow force model for the firmware tests
(tests/test_fw_tile_flow_run.py), the shape of the lk60 MLP (96 inputs, dense 64-64 ReLU, 3
sigmoid outputs in [0, 1]), float32, with fixed weights drawn from seed 0 (not trained: the
tests check the firmware's path, not the forces).

    .venv-train/bin/python tests/data/make_tile_flow_model.py           # (re)write it
    .venv-train/bin/python tests/data/make_tile_flow_model.py --check   # exit 1 if it differs

Needs TensorFlow (``.venv-train``); the main venv only reads the file.
"""
import hashlib
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PATH = os.path.join(HERE, "tile_flow_force.tflite")
SIZES = (96, 64, 64, 3)


def weights(seed=0):
    """[(W, b)] per layer: W ~ N(0, 1 / fan_in) x 0.5 (features of about +-1 px keep the
    sigmoids off their rails), b small."""
    rng = np.random.default_rng(seed)
    out = []
    for a, b in zip(SIZES[:-1], SIZES[1:]):
        out.append(((rng.normal(0, 0.5 / np.sqrt(a), (a, b))).astype(np.float32),
                    rng.normal(0, 0.05, b).astype(np.float32)))
    return out


def build():
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    import tensorflow as tf
    import keras
    x = keras.Input((SIZES[0],), batch_size=1, name="input")
    h = x
    acts = ["relu"] * (len(SIZES) - 2) + ["sigmoid"]
    layers = []
    for n, act in zip(SIZES[1:], acts):
        layer = keras.layers.Dense(n, activation=act)
        h = layer(h)
        layers.append(layer)
    model = keras.Model(x, h)
    for layer, (w, b) in zip(layers, weights()):
        layer.set_weights([w, b])
    return bytes(tf.lite.TFLiteConverter.from_keras_model(model).convert())


def main(argv):
    data = build()
    if "--check" in argv:
        with open(PATH, "rb") as f:
            same = f.read() == data
        print("tile_flow_force.tflite %s" % ("matches" if same else "DIFFERS"))
        return 0 if same else 1
    with open(PATH, "wb") as f:
        f.write(data)
    print("wrote %s: %d bytes, sha256 %s" % (PATH, len(data), hashlib.sha256(data).hexdigest()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

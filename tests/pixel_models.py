"""A flash with the PIXEL force model (models/pixels/force.*: 45x30 image input, 1,350 inputs)
and the shipped terrain model, for the tests of the pixel path (its device time, its faults);
the shipped force model is the tile-flow one (models/force.*), which ``tools.emulate.stage``
takes by default."""
import json
import os
import shutil

from tools import emulate

PIXELS = os.path.join(emulate.MODELS, "pixels")


def pixel_models(dest):
    """A models folder in ``dest``: models/pixels' force sidecar and model, models/' terrain."""
    os.makedirs(dest, exist_ok=True)
    for folder, task in ((PIXELS, "force"), (emulate.MODELS, "terrain")):
        with open(os.path.join(folder, task + ".json")) as f:
            model = json.load(f)["model"]
        for name in (task + ".json", model):
            shutil.copy2(os.path.join(folder, name), dest)
    return dest


def stage_pixels(dest, config=None):
    """``tools.emulate.stage`` of ``dest`` with the pixel force model; (dest, notes)."""
    models = pixel_models(os.path.join(os.path.dirname(os.path.abspath(dest)),
                                       os.path.basename(os.path.abspath(dest)) + "-models"))
    return emulate.stage(dest, config, models=models)

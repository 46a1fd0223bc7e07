"""A task's estimator from its sidecar and model, or a fault naming the file and the field.

    est, model = load("force", faults_mod.FORCE_MODEL, "models", ring, faults)
    if est is not None:
        hashes["force"] = model.sha256

The sidecar is read and checked, then the model's size, before a byte of the model is read;
the loaded model's tensors must be the sidecar's (``model_tensors``). Any exception on the
way, MemoryError included, leaves the task off (None) with its fault set: the other task
runs on.
"""
import backend
import force
import sidecar
import terrain
from tasks import short


def load(task, bit, models, ring, faults):
    """(estimator, backend.Model) of ``task`` ("force" or "terrain"), or (None, None)."""
    name = task + ".json"
    try:
        contract = sidecar.read("%s/%s" % (models, name), task)
        sidecar.model_size(contract)        # before a byte of the model is read
        model = backend.Model(contract)
        shape, outputs, floats = model_tensors(model)
        sidecar.check_tensors(contract, shape, outputs, name, floats)
        if task == "force":
            est = force.estimator(contract, model)
        else:
            est = terrain.TerrainTask(contract, model, ring)
    except (sidecar.SidecarError, backend.ModelError) as e:
        faults.set(bit, str(e))
        return None, None
    except MemoryError:
        faults.set(bit, name + ": MemoryError")
        return None, None
    except Exception as e:                  # whatever a bad file provokes
        faults.set(bit, name + ": " + short(e))
        return None, None
    return est, model


def model_tensors(model):
    """(input shape, output values, float32 tensors?) of a loaded ``backend.Model``: the full
    input shape from ``ml``, (height, width, channels) from ``tf``."""
    net = model.net
    if backend.GENERATION == "ml":
        out = 1
        for d in net.output_shape[0]:
            out *= d
        ints = ("b", "B", "h")
        floats = net.input_dtype[0] not in ints and net.output_dtype[0] not in ints
        return tuple(net.input_shape[0]), out, floats
    out = net.output_height() * net.output_width() * net.output_channels()
    ints = ("uint8", "int8")
    floats = net.input_datatype() not in ints and net.output_datatype() not in ints
    return tuple(model.input_shape), out, floats

"""The stand-in's ``code/numpy/transform.c``: dot (float)."""
from ulab.numpy._create import zeros


def dot(a, b):
    if len(a.shape) == 1 and len(b.shape) == 1:
        if a.shape[0] != b.shape[0]:
            raise ValueError("dimensions do not match")
        da, db = a._d, b._d
        acc = 0.0
        for ka, kb in zip(a._offsets(), b._offsets()):
            acc += da[ka] * db[kb]
        return acc
    rows = a.shape[0] if len(a.shape) == 2 else 1
    inner = a.shape[-1]
    cols = b.shape[1] if len(b.shape) == 2 else 1
    if b.shape[0] != inner:
        raise ValueError("dimensions do not match")
    shape = (rows, cols) if len(b.shape) == 2 else (rows,)
    out = zeros(shape)
    da, db = a._d, b._d
    sa0, sa1 = (a.strides_e if len(a.shape) == 2 else (0, a.strides_e[0]))
    sb0 = b.strides_e[0]
    sb1 = b.strides_e[1] if len(b.shape) == 2 else 0
    o = out._d
    for r in range(rows):
        for c in range(cols):
            acc = 0.0
            ka = a._o + r * sa0
            kb = b._o + c * sb1
            for _ in range(inner):
                acc += da[ka] * db[kb]
                ka += sa1
                kb += sb0
            o[r * cols + c] = acc
    return out


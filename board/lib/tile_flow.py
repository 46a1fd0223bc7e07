"""Tile displacement against the unloaded sole: the ``tile_flow`` force input (contract 1).

The frame, area-resized to the sidecar's size (60x40 for the shipped geometry), is cut into
``tiles`` (rows, cols) tiles inside a ``margin``; each tile's shift against the reference R
(the unloaded sole) is one Lucas-Kanade step,

    [sxx + l  sxy    ] d = -2 [bx]    bx = sum gx (f - R),  by = sum gy (f - R)
    [sxy      syy + l]        [by]    gx = R[x+1] - R[x-1], gy = R[y+1] - R[y-1]

with ``l = ridge (sxx + syy) + 1e-6``: the same function as ``single`` of
``tools/train/tile_flow.py`` (its sign convention: a pattern moving +x columns / +y rows gives
+dx / +dy). The model's 96 inputs are the tiles' dx row by row, then their dy
(docs/model_contract.md, ``input.kind``). Everything is ulab (C) on buffers made once:

- R is the integer mean of a take of ``reference.frames`` still frames, ``(sum + K // 2) //
  K`` (as board/lib/reference.py rounds): ``take.Take`` (shared with the pixel reference)
  checks each frame against the take's anchor and adds the still ones to its uint16 sums; the
  take's last frame puts the sums into R's float (h, w) buffer in place (exact in float32) and
  turns them into R there: ``+ (K // 2 - (K - 1) / 2)``, ``* (1 / K)``, then ``+ 2**23``,
  ``- 2**23``, which rounds to the integer in float32 arithmetic. The offset keeps the value a
  margin of ``1 / (2K)`` from every rounding boundary, so it is ``floor((sum + K//2) / K)``
  exactly. Until the boot take completes the features are zero (the model's unloaded
  output); while a later take runs or waits, R in use stays (the features against it), and
  the take's last frame replaces it at once (that frame's features zero).
- From R, once (in place, in buffers made once): the tiles' sums of gx^2, gy^2, gx gy (as
  ``((gx + gy)^2 - gx^2 - gy^2) / 2``), gx R and gy R, and the inverted, ridged normal
  matrices as ``-2 A^-1`` in two (2 rows, cols) coefficient arrays.
- Per frame, x then y, in one float buffer of the tiled region (36x56 for lk60): the
  gradient taken again from R (3 in-place operations; not kept, which saves 16 kB), times
  the frame's view (in place), the tile sums by accumulating strided views (the tile
  columns, then the tile rows); then ``- sum g R`` and the 2x2 solves as in-place operations
  on (2 rows, cols) arrays, straight into the model's input. Every value up to the solve is
  an integer below 2**24, so exact in float32; only the solve rounds (against numpy's
  float64: within 1e-4 relative, ``tests/test_fw_tile_flow.py``).
- Buffers: R (h w floats), the work buffer, the column sums, seven (2 rows, cols) arrays and
  their views, and the take's (its sums, anchor and difference: 5 B a pixel). Per frame ulab
  allocates only the frame's three views (frombuffer, reshape, the tiled region: 144 B; on
  ``ml`` also the outputs); a take frame nothing more but the check's scalar result, the
  completion one view and its few scalar operands (each a 1-element array in ulab). A float
  buffer is cleared by ``buf -= buf`` (values are finite): no scalar operand.

Written for every supported ulab (5.1.1 2-D on 4.4, 6.7.3 / 6.12 on 4.6 / 5.0): 2-D arrays
and views only, in-place ``+= -= *=`` (a float left operand with a uint8 right one), ``np.
frombuffer``, ``reshape`` of a dense array, ``np.zeros``; no ``out=``, no ``//``, no 3-D.

The estimator the app holds (``force.estimator`` returns it for ``input.kind`` "tile_flow")::

    est = TileFlowEstimator(contract, model)
    fx, fy, fz = est.estimate(sensor.snapshot())   # est.out, reused
    est.tare()              # REQ_TARE: begin a take, resume a waiting one (True)
    est.reference_ready()   # False while a take is in progress
    est.reference_state()   # protocol.REF_TAKING / REF_WAITING / REF_READY

Host API (training, through ``host_emulator.boardlib``; the same code computes the training
features and the deployed ones)::

    tf = boardlib.load("tile_flow", flash="board", device=runtime.Device("4.4"))
    flow = tf.TileFlow(sidecar["input"])    # the force sidecar's input object (the design's)
    flow.set_reference(ref_bytes)           # R = this 60x40 uint8 frame (w*h bytes, row-major)
    # or R from K frames: flow.restart(); flow.add(b) K times (unchecked: chosen frames)
    x = flow.compute(frame_bytes)           # the 96 features: a ulab float ndarray (96,),
    features = x.tolist()                   # reused by the next call (copy it)

``compute`` returns zeros while no reference is complete. The board's frames go through
``step`` (a running take's frames checked for stillness: ``take.py``), ``tare`` is REQ_TARE.
Buffers: ``bytes``, ``bytearray``, ``memoryview`` or a uint8 ndarray of w*h elements
(``numpy_array.tobytes()`` on the host).
"""
from ulab import numpy as np

import force
import take as takes

ROUND = 8388608.0           # 2**23: x + 2**23 - 2**23 rounds x (0 <= x < 2**22) in float32
SMALL = 1e-6                # added to the ridge, as tools/train/tile_flow.py


def geometry(spec):
    """(h, w, rows, cols, th, tw, margin) of a sidecar ``input`` object (checked by
    sidecar.py): the frame, the tile grid, one tile's pixels and the margin."""
    h = spec["resize"]["height"]
    w = spec["resize"]["width"]
    t = spec["tile_flow"]
    rows, cols = t["tiles"]
    m = t["margin"]
    return h, w, rows, cols, (h - 2 * m) // rows, (w - 2 * m) // cols, m


class TileFlow:
    """The tile displacement of frames against a reference, for a sidecar ``input`` object
    ``spec``; ``vector`` (optional) is the flat float ndarray the features go to (the model's
    input tensor: backend.Model.vector_input()), else one is made."""

    def __init__(self, spec, vector=None):
        h, w, rows, cols, th, tw, m = geometry(spec)
        self.frames = spec["reference"]["frames"]
        self.ridge = spec["tile_flow"]["ridge"]
        self.shape = (h, w)
        self.size = h * w
        hh, ww = rows * th, cols * tw          # the tiled region
        self._region = (m, m + hh, m, m + ww)
        n = 2 * rows * cols
        self.vector = np.zeros((n,)) if vector is None else vector
        if self.vector.shape != (n,):
            raise ValueError("tile_flow: vector of %d values, wanted %d" % (self.vector.size, n))
        self._out = self.vector.reshape((2 * rows, cols))   # dx rows, then dy rows: a view
        self._acc = np.zeros((h, w))           # the frames' sums, then R (float, exact)
        self._flat = self._acc.reshape((h * w,))
        a = self._acc
        self._c = a[m:m + hh, m:m + ww]                         # R over the region
        # gx = R[x+1] - R[x-1], gy = R[y+1] - R[y-1] over the region: (plus, minus) views
        self._gx = (a[m:m + hh, m + 1:m + 1 + ww], a[m:m + hh, m - 1:m - 1 + ww])
        self._gy = (a[m + 1:m + 1 + hh, m:m + ww], a[m - 1:m - 1 + hh, m:m + ww])
        p = self._p = np.zeros((hh, ww))        # one product at a time: g f, g^2, g R
        cs = self._cols = np.zeros((hh, cols))  # sums over each tile's columns
        self._pcols = [p[:, k::tw] for k in range(tw)]
        self._crows = [cs[k::th, :] for k in range(th)]
        s = self._sums = np.zeros((2 * rows, cols))     # the tile sums: x rows, then y rows
        self._stop = s[0:rows, :]
        self._sbot = s[rows:2 * rows, :]
        self._k0 = np.zeros((2 * rows, cols))   # sum g R
        self._a1 = np.zeros((2 * rows, cols))   # -2 ixx over -2 iyy
        self._a2 = np.zeros((2 * rows, cols))   # -2 ixy over -2 ixy
        q = np.zeros((4 * rows, cols))          # the reference's sxx, syy, sxy, det
        self._q = [q[i * rows:(i + 1) * rows, :] for i in range(4)]
        self._k0v = (self._k0[0:rows, :], self._k0[rows:2 * rows, :])
        self._av = (self._a1[0:rows, :], self._a1[rows:2 * rows, :],
                    self._a2[0:rows, :], self._a2[rows:2 * rows, :])
        t = self._t = np.zeros((2 * rows, cols))
        self._ttop = t[0:rows, :]
        self._tbot = t[rows:2 * rows, :]
        # its sums and anchor; the check's difference in the work buffer's bytes (free then)
        self._take = takes.Take(spec["reference"], h * w, p)
        self.have = False       # R is complete and in use (the features flow)
        self.busy = True        # a take is running: the next frame is a take frame
        self.plain = False      # R in use and no take running: a plain frame (one test)
        self.restart()

    # the reference ---------------------------------------------------------------------
    def restart(self):
        """Drop R and take it anew over the next still frames (boot; host API): the
        features are zero until the take completes."""
        self._take.begin()
        self.have = False
        self._mode()
        self._out -= self._out

    def _mode(self):
        """``busy`` and ``plain`` from the take's state and R (after every change of them)."""
        self.busy = self._take.state == takes.TAKING
        self.plain = self.have and not self.busy

    def tare(self):
        """REQ_TARE (``take.Take.request``): begin a take, resume a waiting one, or nothing
        while one runs; R stays in use meanwhile."""
        self._take.request()
        self._mode()

    def state(self):
        """The take's state: ``protocol.REF_TAKING`` / ``REF_WAITING`` / ``REF_READY``."""
        return self._take.state

    def ready(self):
        """R is complete and no take is in progress."""
        return self._take.state == takes.READY

    def add(self, buf):
        """One frame (w*h uint8) into the take, unchecked (host API: the frames are chosen
        unloaded); True once R is complete."""
        if self._take.add(np.frombuffer(buf, dtype=np.uint8)):
            self._prepare()
        self._mode()
        return self.ready()

    def set_reference(self, buf):
        """R = the frame ``buf`` (w*h uint8) itself, at once (host API)."""
        t = self._take
        t.begin()
        t.add(np.frombuffer(buf, dtype=np.uint8))
        t.state = takes.READY
        self._prepare()
        self._mode()

    def take(self, px):
        """A take frame ``px`` (a flat uint8 ndarray of w*h): checked and added to the take
        (``take.Take.offer``); on its last frame, R and what the frames need of it
        (:meth:`_prepare`): True then."""
        done = self._take.offer(px)
        if done:
            self._prepare()
        self._mode()
        return done

    def _prepare(self):
        """R from the take's sums, then each tile's sums of gx^2, gy^2, gx gy (as ((gx +
        gy)^2 - gx^2 - gy^2) / 2: exact integers), gx R, gy R, and the coefficients of the
        solve; in place, in buffers made once. The old R is replaced at once."""
        t = self._take
        k = t.n
        f = self._flat
        f -= f
        f += t.sums                     # float += uint16, in place: exact
        a = self._acc
        a += k // 2 - (k - 1) / 2       # 0.5 for even K, 0 for odd: never at a .5
        a *= 1.0 / k
        a += ROUND
        a -= ROUND                      # R = (sum + K // 2) // K, exact
        p = self._p
        sxx, syy, sxy, d = self._q
        self._square(self._gx, None, sxx)
        self._square(self._gy, None, syy)
        self._square(self._gx, self._gy, sxy)
        sxy -= sxx
        sxy -= syy
        sxy *= 0.5
        k0x, k0y = self._k0v
        self._gradient(self._gx)
        p *= self._c
        self._tile_sums(k0x)            # sum gx R
        self._gradient(self._gy)
        p *= self._c
        self._tile_sums(k0y)            # sum gy R
        self._coefficients()
        self.have = True
        self._out -= self._out          # the take's last frame's features are zero

    def _coefficients(self):
        """``-2 A^-1`` of each tile's ridged normal matrix A = [[sxx + l, sxy], [sxy, syy +
        l]], l = ridge (sxx + syy) + 1e-6, into ``_a1`` (-2 ixx over -2 iyy) and ``_a2``
        (-2 ixy twice): ``-2 A^-1 = [[syy + l, -sxy], [-sxy, sxx + l]] / d``, ``d = -det / 2``."""
        sxx, syy, sxy, d = self._q
        t = self._ttop
        d -= d
        d += sxx
        d += syy
        d *= self.ridge
        d += SMALL                      # l
        sxx += d
        syy += d
        d -= d
        d += sxx
        d *= syy
        t -= t
        t += sxy
        t *= sxy
        d -= t                          # det
        d *= -0.5
        xx, yy, xy, yx = self._av
        for v, src in ((xx, syy), (yy, sxx), (xy, sxy)):
            v -= v
            v += src
            v /= d
        xy *= -1.0
        yx -= yx
        yx += xy

    def _square(self, g, h, out):
        """``out`` = the tiles' sums of ``(g + h)^2`` (``h`` None: g^2)."""
        p = self._p
        self._gradient(g)
        if h is not None:
            p += h[0]
            p -= h[1]
        p *= p
        self._tile_sums(out)

    def _gradient(self, g):
        """The work buffer = the gradient ``g`` (its (plus, minus) views of R)."""
        p = self._p
        p -= p
        p += g[0]
        p -= g[1]

    def _tile_sums(self, out):
        """``out`` (rows, cols) = the work buffer's tile sums: each tile's columns, then its
        rows, by adding strided views."""
        c = self._cols
        c -= c
        for v in self._pcols:
            c += v
        out -= out
        for v in self._crows:
            out += v

    # the features ----------------------------------------------------------------------
    def compute(self, buf):
        """The features of the frame ``buf`` (w*h uint8): ``vector`` (zero while R is not
        complete); host API."""
        px = np.frombuffer(buf, dtype=np.uint8)
        if px.size != self.size:
            raise ValueError("tile_flow: frame of %d pixels, wanted %d" % (px.size, self.size))
        if self.have:
            self.features(px.reshape(self.shape))
        return self.vector

    def step(self, px):
        """One camera frame ``px`` (a flat uint8 ndarray of w*h): a take frame while a take
        runs (its last one: features zero); then, with R in use, its features into
        ``vector`` (without R they stay zero)."""
        if self.plain:                  # the plain frame: one attribute test
            self.features(px.reshape(self.shape))
        elif not (self.busy and self.take(px)) and self.have:
            self.features(px.reshape(self.shape))

    def features(self, px):
        """``vector`` = the features of ``px`` (a 2-D uint8 (h, w) ndarray) against R."""
        r = self._region                # (few locals: the call state stays off the heap)
        f = px[r[0]:r[1], r[2]:r[3]]
        p = self._p
        self._gradient(self._gx)
        p *= f
        self._tile_sums(self._stop)     # sum gx f
        self._gradient(self._gy)
        p *= f
        self._tile_sums(self._sbot)     # sum gy f
        self._solve()

    def _solve(self):
        s = self._sums
        s -= self._k0                   # sum g (f - R): bx over by
        out = self._out
        out -= out
        out += s
        out *= self._a1                 # -2 ixx bx over -2 iyy by
        t = self._t
        t -= t
        v = self._ttop
        v += self._sbot
        v = self._tbot
        v += self._stop
        t *= self._a2                   # -2 ixy by over -2 ixy bx
        out += t


class TileFlowEstimator:
    """Force in N from frames for a tile-flow force model (``input.kind`` "tile_flow"): the
    frame area-resized in place, its tile displacement into the model's input tensor, the
    model, ``output.scaling``. The same interface as ``force.ForceEstimator``."""

    def __init__(self, contract, model):
        spec = contract["input"]
        resize = spec["resize"]
        self.width = resize["width"]
        self.height = resize["height"]
        self.hint = force.image.AREA if resize["method"] == "area" else 0
        self.checked = False
        self.model = model
        self.flow = TileFlow(spec, model.vector_input())
        self.step = self.flow.step
        self.predict = model.predict_input
        scaling = contract["output"]["scaling"]
        self.low = scaling["min"]
        self.span = [scaling["max"][i] - scaling["min"][i] for i in range(3)]
        self.out = [0.0, 0.0, 0.0]

    def tare(self):
        """REQ_TARE: a take of the reference (``TileFlow.tare``; the old one stays in use
        until it completes): True."""
        self.flow.tare()
        return True

    def reference_ready(self):
        return self.flow.ready()

    def reference_state(self):
        """``protocol.REF_TAKING`` / ``REF_WAITING`` / ``REF_READY``: the take's state."""
        return self.flow.state()

    def estimate(self, img):
        """[fx, fy, fz] in N: ``self.out``, the same list every call."""
        if force._HAS_SIZE:
            img = img.scale(x_size=self.width, y_size=self.height, hint=self.hint)
        else:
            img = img.scale(x_scale=self.width / img.width(), y_scale=self.height / img.height(),
                            hint=self.hint)
        if not self.checked:
            force.check(img, self.width, self.height)
            self.checked = True
        self.step(np.frombuffer(img.bytearray(), dtype=np.uint8))
        y = self.predict()
        self.out[0] = y[0] * self.span[0] + self.low[0]
        self.out[1] = y[1] * self.span[1] + self.low[1]
        self.out[2] = y[2] * self.span[2] + self.low[2]
        return self.out

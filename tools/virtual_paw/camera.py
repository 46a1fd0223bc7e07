"""The paw's camera: 240x160 grayscale frames of the inked dot lattice inside the sole.

Image formation, for one unit (:class:`tools.virtual_paw.unit.Unit`):

1. Rest pattern: a triangular lattice (pitch, angle, per-dot placement error, missing dots) in
   sole coordinates, precomputed once per unit together with each dot's radius and ink density.
2. Deformation: :func:`tools.virtual_paw.elastic.deform` moves and enlarges the dots.
3. Camera: sole -> image by the unit's offset, rotation and scale about the image centre.
4. Dots are drawn as discs with a linear edge ramp whose width is the lens blur (edge spread),
   each as a 13x13 patch taken from a per-unit bank (1/8-pixel offsets, 1/8-pixel radius
   steps); the patches are summed with one ``np.bincount``.
5. Light: two side LEDs with inverse-square falloff and the unit's asymmetry, lens vignetting
   (cos^4) and the sensor's fixed-pattern gain, precomputed; per frame an exposure gain.
6. Noise: shot + read noise, ``sigma = sqrt(1.0 + 0.04 G I)`` DN, drawn from a per-unit pool of
   normal deviates at a random offset (one slice per frame, so a frame stays well under 1 ms).
   ``G`` is the sensor's analog gain relative to unity (fewer electrons per DN at the same
   mean level, so G times the shot-noise variance): 1 for the default paw; the ``paper``
   preset (:data:`PRESETS`) sets the gain fitted to the paper's force figures with true labels,
   ``paper-rig`` the gain fitted with the published rig's labels (``--rig paper``,
   ``make calibration``; docs/calibration.md).
7. Quantisation to uint8 with clipping (over-exposure saturates at 255).

Without ``rng`` a frame has no noise and unit exposure: ``render(0, 0, 0)`` is the rest pattern.
"""
import numpy as np

from tools.virtual_paw import elastic
from tools.virtual_paw.unit import Unit

HEIGHT, WIDTH = 160, 240
PATCH = 13                      # dot patch size; radius * max scale + blur / 2 must stay < 6.5 px
PAD = PATCH                     # canvas margin so patches never leave the canvas
NOISE_POOL = 1 << 18
SUBPIXEL = 8                    # dot positions are drawn to 1/8 pixel
R_MIN, R_STEP = 1.0, 0.125      # dot radius bank (px)
# the clip ufunc np.clip ends in (host speed: one pass, without np.clip's Python wrappers;
# np.clip where numpy keeps it elsewhere)
_clip = getattr(getattr(getattr(np, "_core", None), "umath", None), "clip", None) or np.clip
# named camera settings: "default" is the shipped paw's (make data, the walk), "paper" the one
# calibrated against the published force figures with true labels, "paper-rig" the one
# calibrated with them together with the published rig's labels (tools/virtual_paw/rig.py,
# make calibration; docs/calibration.md)
PRESETS = {"default": {"noise_gain": 1.0}, "paper": {"noise_gain": 3.0},
           "paper-rig": {"noise_gain": 2.0}}


class Camera:
    """Renders frames of one unit. ``unit`` is a :class:`Unit` or its seed.

    ``matrix`` (2x2) is the linear part of the sole -> image mapping (rotation and scale), so a
    shear direction q in the paw frame appears along ``matrix @ q`` in the image.
    ``preset`` names the camera settings of :data:`PRESETS` (default: the shipped paw's).
    """

    def __init__(self, unit=0, preset="default"):
        if preset not in PRESETS:
            raise ValueError("camera preset %r: not one of %s" % (preset, ", ".join(PRESETS)))
        self.preset = preset
        self.noise_gain = PRESETS[preset]["noise_gain"]
        self.unit = unit if isinstance(unit, Unit) else Unit(unit)
        u = self.unit
        rng = np.random.default_rng(u.pattern_seed)
        th = np.radians(u.camera_rotation)
        self.matrix = (u.camera_scale * np.array([[np.cos(th), -np.sin(th)],
                                              [np.sin(th), np.cos(th)]])).astype(np.float32)
        self._t = (np.array([WIDTH / 2.0, HEIGHT / 2.0]) + u.camera_offset).astype(np.float32)
        self.rest = self._lattice(rng)
        n = len(self.rest)
        self.radius = (u.dot_radius * rng.normal(1.0, 0.05, n)).astype(np.float32)
        self.ink = np.clip(u.ink_contrast * rng.normal(1.0, 0.06, n), 0.2, 0.95).astype(np.float32)
        self.light = self._illumination(rng)
        self.sigma = np.sqrt(1.0 + 0.04 * self.noise_gain * self.light).astype(np.float32)
        self._noise = rng.standard_normal(NOISE_POOL + HEIGHT * WIDTH, dtype=np.float32)
        k = np.arange(PATCH) - PATCH // 2
        self._kidx = (k[:, None] * (WIDTH + 2 * PAD) + k[None, :])[None]
        self._sprites = self._sprite_bank(k)
        rows = (self._sprites != 0).any(axis=(1, 2, 4)) | (self._sprites != 0).any(axis=(1, 2, 3))
        self._support = np.array([np.abs(np.flatnonzero(r) - PATCH // 2).max(initial=0)
                                  for r in rows])   # half-width of each radius' non-zero patch
        self._lo = np.float32(PATCH // 2 - PAD)
        self._hi = np.array([WIDTH, HEIGHT], np.float32) + (PAD - PATCH // 2 - 1)
        # Host speed only: without load deform() moves no dot (displacements +-0, scale 1)
        # whatever the orientation, so every unloaded frame (all of a swing) has the dots of
        # dots(0, 0, 0), kept read-only, and their lit pattern is kept apart from the last one.
        self._unloaded = None
        self._unloaded = tuple(a.copy() for a in self.dots())
        for a in self._unloaded:
            a.flags.writeable = False
        self._last_key = self._rest_lit = None
        self._banks = {}                        # support h -> sprites of that window, flat
        self._lit = np.empty((HEIGHT, WIDTH), np.float32)
        self._ink = np.empty((HEIGHT, WIDTH))
        self._img = np.empty((HEIGHT, WIDTH), np.float32)
        self._shot = np.empty((HEIGHT, WIDTH), np.float32)

    def _lattice(self, rng):
        """Rest dot centres (n, 2) in sole pixels: the dots that fall inside the padded canvas."""
        u = self.unit
        p = u.lattice_pitch
        span = 1.45 * np.hypot(WIDTH, HEIGHT) / 2.0
        rows = np.arange(-int(span / (p * 0.866)) - 1, int(span / (p * 0.866)) + 2)
        cols = np.arange(-int(span / p) - 1, int(span / p) + 2)
        j, i = np.meshgrid(rows, cols, indexing="ij")
        pts = np.stack([(i + 0.5 * (j % 2)) * p, j * p * np.sqrt(3.0) / 2.0], -1).reshape(-1, 2)
        a = np.radians(u.lattice_angle)
        pts = pts @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        pts += rng.normal(0.0, u.jitter, pts.shape)
        img = self.to_image(pts)
        margin = PAD - PATCH // 2 - 1
        keep = ((img[:, 0] > -margin) & (img[:, 0] < WIDTH + margin) &
                (img[:, 1] > -margin) & (img[:, 1] < HEIGHT + margin))
        keep &= rng.random(len(pts)) >= u.missing_fraction
        return pts[keep].astype(np.float32)

    def _illumination(self, rng):
        """Background brightness (H, W) in DN: two LEDs, vignetting, fixed-pattern gain."""
        u = self.unit
        y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
        light = np.zeros_like(x)
        for side, gain in ((-1, 1.0 - u.led_asymmetry / 2), (1, 1.0 + u.led_asymmetry / 2)):
            lx, ly, h = WIDTH / 2.0 + side * 150.0, HEIGHT / 2.0, 90.0
            light += gain * h ** 3 / ((x - lx) ** 2 + (y - ly) ** 2 + h * h) ** 1.5
        r2 = ((x - WIDTH / 2.0) ** 2 + (y - HEIGHT / 2.0) ** 2) / (1.3 * WIDTH) ** 2
        light *= 1.0 / (1.0 + r2) ** 2
        light *= u.led_brightness / light.max()
        light *= 1.0 + 0.01 * rng.standard_normal(light.shape)
        return light.astype(np.float32)

    def _sprite_bank(self, k):
        """Dot coverage patches (radius, sub-row, sub-column, PATCH, PATCH): a disc with a linear
        edge ramp as wide as the lens blur, at every 1/SUBPIXEL offset and R_STEP radius."""
        blur = self.unit.focus_blur
        radii = np.arange(R_MIN, PATCH // 2 - blur / 2 + R_STEP / 2, R_STEP)
        off = np.arange(SUBPIXEL) / SUBPIXEL
        dy = k[None, :] - off[:, None]
        dist = np.sqrt(dy[:, None, :, None] ** 2 + dy[None, :, None, :] ** 2)
        cover = (radii[:, None, None, None, None] - dist[None]) / blur + 0.5
        return np.clip(cover, 0.0, 1.0).astype(np.float32)

    def to_image(self, points):
        """Map sole points (n, 2) to image pixels (x = column, y = row)."""
        return points @ self.matrix.T + self._t

    def contact_centre(self, roll, pitch):
        """Image position (x, y) of the contact centre for roll and pitch in degrees."""
        return self.to_image(np.array([elastic.contact_centre(roll, pitch)], np.float32))[0]

    def dots(self, fx=0.0, fy=0.0, fz=0.0, roll=0.0, pitch=0.0, yaw=0.0):
        """Deformed dot centres (n, 2) in image pixels and radii (n,) in pixels.

        ``yaw`` is accepted for a uniform signature: with forces in the paw frame it does not
        change the image (see :mod:`tools.virtual_paw.elastic`).
        """
        if fx == 0.0 and fy == 0.0 and fz <= 0.0 and self._unloaded is not None:
            return self._unloaded          # no load moves no dot (host speed only)
        du, scale = elastic.deform(self.rest, fx, fy, fz, roll, pitch, self.unit.stiffness)
        return self.to_image(self.rest + du), self.radius * scale * self.unit.camera_scale

    def render(self, fx=0.0, fy=0.0, fz=0.0, roll=0.0, pitch=0.0, yaw=0.0, rng=None):
        """One uint8 frame (160, 240) for a paw-frame force (N) and orientation (deg)."""
        xy, rad = self.dots(fx, fy, fz, roll, pitch, yaw)
        if xy is self._unloaded[0]:         # the lit pattern of the unloaded sole, kept
            if self._rest_lit is None:
                self._rest_lit = self._light_pattern(xy, rad).copy()
                self._last_key = None       # self._lit now holds the unloaded pattern
            lit = self._rest_lit
        else:                               # or the last one when the dots are where they were
            key = xy.tobytes() + rad.tobytes()
            if key != self._last_key:
                self._light_pattern(xy, rad)
                self._last_key = key
            lit = self._lit
        img = self._img
        if rng is not None:
            np.multiply(lit, np.float32(np.exp(rng.normal(0.0, 0.02))), out=img)
            off = int(rng.integers(NOISE_POOL))
            noise = self._noise[off:off + HEIGHT * WIDTH].reshape(HEIGHT, WIDTH)
            img += np.multiply(self.sigma, noise, out=self._shot)
        else:
            np.copyto(img, lit)
        img += np.float32(0.5)
        _clip(img, np.float32(0), np.float32(255), out=img)      # np.clip(img, 0, 255)
        return img.astype(np.uint8)

    def _light_pattern(self, xy, rad):
        """``self._lit`` (H, W) float32, returned: the light that the dots at ``xy`` (n, 2)
        with radii ``rad`` let through, before exposure and noise (steps 3-5 above)."""
        # np.clip and np.round as the ufuncs they end in (minimum of maximum, rint): the same
        # numbers without numpy's Python wrappers (host speed only, as is all that follows)
        s = np.rint((np.minimum(np.maximum(xy, self._lo), self._hi) + PAD) * SUBPIXEL)
        base, frac = np.divmod(s.astype(np.intp), SUBPIXEL)
        ri = np.rint((rad - R_MIN) / R_STEP).astype(np.intp)
        ri = np.minimum(np.maximum(ri, 0), len(self._sprites) - 1)
        # only the patch window where this frame's sprites are not zero (zeros add nothing to
        # the sums, so the image is the same), gathered from a flat bank
        bank, kidx = self._bank(int(np.maximum.reduce(self._support[ri])))
        cover = bank.take((ri * SUBPIXEL + frac[:, 1]) * SUBPIXEL + frac[:, 0], axis=0)
        cover *= self.ink[:, None]
        idx = (base[:, 1] * (WIDTH + 2 * PAD) + base[:, 0])[:, None] + kidx
        ink = np.bincount(idx.ravel(), cover.ravel(), (HEIGHT + 2 * PAD) * (WIDTH + 2 * PAD))
        ink = ink.reshape(HEIGHT + 2 * PAD, WIDTH + 2 * PAD)[PAD:PAD + HEIGHT, PAD:PAD + WIDTH]
        # light * float32(1 - min(ink, 1)) as 1 - ink (float64), rounded to float32, clipped
        # at 0 (for ink > 1 both give +0.0, else the same 1 - ink), times the light
        np.subtract(1.0, ink, out=self._ink)
        lit = self._lit
        np.copyto(lit, self._ink, casting="same_kind")
        _clip(lit, np.float32(0), np.float32(np.inf), out=lit)
        return np.multiply(lit, self.light, out=lit)

    def _bank(self, h):
        """Sprites cut to the (2h+1)^2 window about the patch centre, one flat row per (radius,
        sub-row, sub-column), and the canvas offsets of that window; of the window only the
        pixels where some sprite of a radius whose support fits it is not zero (the only
        radii drawn with this window: a zero adds nothing to a pixel's sum, so the image is
        the same; the kept pixels stay in their order)."""
        got = self._banks.get(h)
        if got is None:
            win = slice(PATCH // 2 - h, PATCH // 2 + h + 1)
            cut = self._sprites[:, :, :, win, win]
            used = (cut[self._support <= h] != 0).any(axis=(0, 1, 2)).ravel()
            bank = np.ascontiguousarray(cut.reshape(-1, (2 * h + 1) ** 2)[:, used])
            got = (bank, self._kidx[0, win, win].ravel()[used])
            self._banks[h] = got
        return got

    def render_batch(self, poses, rng=None, progress=False):
        """Frames (N, 160, 240) for ``poses`` (N, 6) of fx, fy, fz, roll, pitch, yaw."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 6)
        out = np.empty((len(poses), HEIGHT, WIDTH), np.uint8)
        it = range(len(poses))
        if progress:
            from tqdm import tqdm
            it = tqdm(it, desc="frames", unit="frame")
        for i in it:
            out[i] = self.render(*poses[i], rng=rng)
        return out


"""Contact mechanics of the sole: how a 3-D contact force moves and enlarges the inked dots.

The dots sit on the inner face of a silicone layer (Shore 10A, nearly incompressible, Poisson
ratio nu = 0.5). Coordinates are the sole's own, in image pixels at nominal magnification, x along
the paw's +x (fore) axis and y along +y (lateral); :mod:`camera` maps them into the image.

Model (docs/virtual_paw.md derives and discusses it):

- Contact centre. The sole is a hemisphere; the ground touches it where its normal is vertical,
  so tilting the paw moves the contact across the sole:
  ``c = (R_x sin(pitch), R_y sin(roll))`` with R_x = 100 px, R_y = 80 px. Yaw turns the paw about
  its own axis and leaves the contact where it is (it acts through the world-to-paw rotation of the
  force, :func:`tools.virtual_paw.gait.to_paw_frame`).
- Contact radius (Hertz): ``a = a0 (Fz / (k F_ref))^(1/3)``, at least ``a_min``.
- Saturation: Shore 10A silicone stiffens as it is squeezed, so the Hertz indentation
  ``(Fz / k F_n)^(2/3)`` and the shear load ``|Q| / k Q_s`` pass through ``tanh``.
- Normal load (Boussinesq, regularised by the contact radius and with the bonded-layer decay
  ``exp(-r / L)``): dots move radially out of the contact,
  ``u_n = U_n tanh((Fz / k F_n)^(2/3)) * 2 a d / (r^2 + a^2) * exp(-r / L)``, d = p - c, and grow
  (the bulge brings the surface nearer the lens):
  ``s = 1 + S_n tanh(...) exp(-r^2 / (2 (1.3 a)^2))``.
- Shear (Cerruti, nu = 0.5, regularised with rho^2 = r^2 + a_t^2, a_t = a + 8 px):
  ``u_t = U_t tanh(|Q| / k Q_s) * (2 a_ref / (a + a_ref)) * (a_t / rho)
  * (q + (q . d) d / rho^2) * exp(-r / L)`` with q = Q / |Q| (Cerruti's 2:1 ratio of the
  displacement along and across the load); the centre moves by
  ``U_t tanh(...) (2 a_ref / (a + a_ref))`` along the shear, a wider contact is stiffer in shear.

k is the unit's ``stiffness``. All functions are vectorised over the dots.
"""
import numpy as np

R_X, R_Y = 100.0, 80.0       # px: contact travel for pitch / roll (sole radius seen by camera)
A0, A_MIN, A_REF = 22.0, 4.0, 20.0   # px: contact radius at F_REF, floor, shear reference
F_REF = 60.0                 # N
F_N = 70.0                   # N: normal load scale of the stiffening
Q_S = 70.0                   # N: shear load scale of the stiffening
U_N = 5.0                    # px: peak radial displacement at saturation
S_N = 0.45                   # relative dot growth at saturation
U_T = 7.0                    # px: shear displacement of the contact centre at saturation
DECAY = 110.0                # px: bonded-layer decay length


def contact_centre(roll, pitch):
    """Contact centre (x, y) in sole pixels for roll and pitch in degrees."""
    return (R_X * np.sin(np.radians(pitch)), R_Y * np.sin(np.radians(roll)))


def contact_radius(fz, stiffness=1.0):
    """Hertz contact radius in pixels for normal load ``fz`` (N)."""
    return max(A_MIN, A0 * (max(fz, 0.0) / (stiffness * F_REF)) ** (1.0 / 3.0))


def normal_level(fz, stiffness=1.0):
    """Saturating normal deformation level in 0..1 (tanh of the Hertz indentation)."""
    return float(np.tanh((max(fz, 0.0) / (stiffness * F_N)) ** (2.0 / 3.0)))


def shear_level(fx, fy, stiffness=1.0):
    """Saturating shear deformation level in 0..1."""
    return float(np.tanh(np.hypot(fx, fy) / (stiffness * Q_S)))


def deform(points, fx, fy, fz, roll, pitch, stiffness=1.0):
    """Displacement (n, 2) and dot scale (n,) of rest ``points`` (n, 2) under the contact."""
    # contact_centre, contact_radius, normal_level and shear_level written out (the same
    # operations: one frame calls no Python function but einsum's; host speed only)
    d = points - np.array([R_X * np.sin(np.radians(pitch)), R_Y * np.sin(np.radians(roll))],
                          dtype=points.dtype)
    r2 = np.einsum("ij,ij->i", d, d)
    decay = np.exp(-np.sqrt(r2) / DECAY)
    fz = max(fz, 0.0)
    a = max(A_MIN, A0 * (fz / (stiffness * F_REF)) ** (1.0 / 3.0))
    level_n = float(np.tanh((fz / (stiffness * F_N)) ** (2.0 / 3.0)))
    u = d * (U_N * level_n * 2.0 * a * decay / (r2 + a * a))[:, None]
    scale = 1.0 + S_N * level_n * np.exp(-r2 / (2.0 * (1.3 * a) ** 2))
    q = np.hypot(fx, fy)
    if q > 0.0:
        qhat = np.array([fx / q, fy / q], dtype=points.dtype)
        a_t = a + 8.0
        rho2 = r2 + a_t * a_t
        amp = U_T * float(np.tanh(q / (stiffness * Q_S))) * 2.0 * A_REF / (a + A_REF)
        w = amp * a_t / np.sqrt(rho2) * decay
        u += w[:, None] * (qhat + d * ((d @ qhat) / rho2)[:, None])
    return u, scale

"""The labels a force rig records, as against the force the paw bears (``--rig``).

The virtual paw renders each frame from the true paw-frame force; a rig measures that force
in its own frame and turns it into the paw's with a measured orientation, and what it writes
as the label carries that measurement's error. The published rig (ntnu-arl/trace_paw@667beef):

- ``SmartPawDataset/dataCleaning.py`` step 4: the F/T sensor's force (it sits under the
  platform) is rotated by the relative orientation of paw and platform,
  ``force_vec2 = rot_matrix @ force_vec`` with ``R.from_euler('zyx', [yaw, pitch, roll])``,
  per frame, and a negative Fz set to 0;
- that orientation comes from one OAK-D Lite frame per sample
  (``SmartPawDataset/sensors/Oakd_Lite/aruco_pose.py``: two 2-cm ArUco markers, one on the
  platform and one on the paw, each posed by ``cv2.solvePnP`` from its four corners,
  ``estimateRelativePose`` their relative rotation as z-y-x Euler angles), so each label is
  rotated by that frame's pose error as well.

Preset ``paper`` (:data:`PRESETS`) draws a yaw error per frame, N(0, ``yaw_error_deg``^2), and
writes the force rotated by it about the paw's z axis: Fx and Fy mix, Fz is unchanged; the
yaw label carries the same error. The geometry is the published pipeline's; the error's size
(2 degrees) is **fitted** to the paper's per-axis test MAE (docs/calibration.md): no accuracy
of the published pose estimate is known. Errors in roll and pitch would move Fz as well, by
about Fx and Fy times the angle; the paper's Fz error leaves no room for them on this paw, so
the preset has none (fitted, not measured). ``default``: the labels are the true force.

The errors have their own random stream, ``default_rng([seed, 4])``, drawn for all frames in
order, so the frames, clips and reference frames of a dataset are the same with and without a
rig preset, and a shorter dataset's label errors are the first of a longer one's.
"""
import numpy as np

PRESETS = {"default": {"yaw_error_deg": 0.0}, "paper": {"yaw_error_deg": 2.0}}


def measured(poses, seed, preset="default"):
    """``poses`` (N, 6) of fx, fy, fz, roll, pitch, yaw (N, deg) as the rig of ``preset``
    records them: a new array; the input is not changed."""
    if preset not in PRESETS:
        raise ValueError("rig preset %r: not one of %s" % (preset, ", ".join(PRESETS)))
    poses = np.array(poses, dtype=np.float64).reshape(-1, 6)
    sigma = PRESETS[preset]["yaw_error_deg"]
    if not sigma or not len(poses):
        return poses
    err = np.random.default_rng([int(seed), 4]).normal(0.0, sigma, len(poses))
    a = np.radians(err)
    c, s = np.cos(a), np.sin(a)
    fx, fy = poses[:, 0].copy(), poses[:, 1].copy()
    poses[:, 0] = c * fx - s * fy
    poses[:, 1] = s * fx + c * fy
    poses[:, 2] = np.maximum(poses[:, 2], 0.0)      # dataCleaning.py: a negative Fz is 0
    poses[:, 5] += err
    return poses


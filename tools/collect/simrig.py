"""A simulated rig for tests and demos, driven by ground truth (e.g. the virtual paw's).

- :class:`NetFTSimulator`: a Net F/T box on loopback speaking RDT over UDP; it streams the
  wrench given by ``wrench_at(t_host)`` at ``rate`` Hz once a client asks for streaming.
- :class:`MarkerScene`: renders the platform and paw ArUco markers seen by a pinhole camera, for
  a given paw rotation relative to the platform.
"""
import socket
import threading
import time

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from tools.collect.ftsensor import (CMD_SET_BIAS, CMD_START_REALTIME, CMD_STOP, RDT_HEADER,
                                    RDT_RECORD, RDT_REQUEST)
from tools.collect.pose import marker_object_points


class NetFTSimulator:
    """RDT server on 127.0.0.1; call ``close()`` to stop it."""

    def __init__(self, wrench_at, rate=1000.0, counts=1e6, host="127.0.0.1", port=0,
                 clock=time.monotonic):
        self.wrench_at = wrench_at
        self.period = 1.0 / rate
        self.counts = counts
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self.client = None
        self.bias = np.zeros(6)
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self):
        next_t = self.clock()
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(64)
                header, command, _ = RDT_REQUEST.unpack(data[:RDT_REQUEST.size])
                if header == RDT_HEADER:
                    if command == CMD_START_REALTIME:
                        self.client = addr
                        next_t = self.clock()
                    elif command == CMD_STOP:
                        self.client = None
                    elif command == CMD_SET_BIAS:
                        self.bias = np.asarray(self.wrench_at(self.clock()), dtype=float)
            except (socket.timeout, BlockingIOError):
                pass
            except OSError:
                return
            while self.client is not None and self.clock() >= next_t:
                w = np.asarray(self.wrench_at(next_t), dtype=float) - self.bias
                counts = np.round(w * self.counts).astype(np.int64)
                self.sent += 1
                packet = RDT_RECORD.pack(self.sent & 0xFFFFFFFF, self.sent & 0xFFFFFFFF, 0,
                                         *[int(c) for c in counts])
                try:
                    self.sock.sendto(packet, self.client)
                except OSError:
                    return
                next_t += self.period
            self.sock.settimeout(max(0.0005, next_t - self.clock()) if self.client else 0.05)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


class MarkerScene:
    """Two markers (platform, paw) in front of a pinhole camera (OpenCV conventions)."""

    def __init__(self, paw_id=1, platform_id=0, marker_length=0.05, size=(1280, 960), focal=1200.0,
                 dictionary=cv2.aruco.DICT_5X5_100, marker_px=200, tilt=(15.0, 5.0)):
        self.size = size
        self.K = np.array([[focal, 0, size[0] / 2.0], [0, focal, size[1] / 2.0], [0, 0, 1.0]])
        self.dist = np.zeros(5)
        self.length = marker_length
        self.ids = (paw_id, platform_id)
        d = cv2.aruco.getPredefinedDictionary(dictionary)
        self.images = {}
        for i in self.ids:
            img = cv2.aruco.generateImageMarker(d, i, marker_px, borderBits=1)
            self.images[i] = cv2.copyMakeBorder(img, 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
        self.marker_px = marker_px
        # The camera sees the platform obliquely (``tilt``: degrees about its x and y axes), as a
        # rig should mount it: a marker seen head-on has an ambiguous tilt (IPPE's two
        # solutions), which costs degrees. The paw sits beside the platform marker.
        self.R_cam_platform = Rotation.from_euler("xyz", [180 + tilt[0], tilt[1], 0],
                                                  degrees=True).as_matrix()
        self.t_platform = np.array([-0.05, 0.0, 0.35])
        self.t_paw = np.array([0.05, 0.0, 0.35])

    def _warp(self, canvas, marker_id, R, t):
        half_quiet = self.length / 2.0 * (self.marker_px + 80) / self.marker_px
        obj = marker_object_points(2 * half_quiet)
        img_pts, _ = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, self.K, self.dist)
        src = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32) * (self.marker_px + 80)
        H = cv2.getPerspectiveTransform(src - 0.5, img_pts.reshape(4, 2).astype(np.float32))
        warped = cv2.warpPerspective(self.images[marker_id], H, self.size, borderValue=0,
                                     flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full_like(self.images[marker_id], 255), H, self.size,
                                   borderValue=0)
        canvas[mask > 127] = warped[mask > 127]

    def render(self, roll, pitch, yaw, noise=2.0, rng=None):
        """Gray image for the paw at (roll, pitch, yaw) degrees relative to the platform."""
        R_rel = Rotation.from_euler("ZYX", [yaw, pitch, roll], degrees=True).as_matrix()
        canvas = np.full((self.size[1], self.size[0]), 90, np.uint8)
        paw, platform = self.ids
        self._warp(canvas, platform, self.R_cam_platform, self.t_platform)
        self._warp(canvas, paw, self.R_cam_platform @ R_rel, self.t_paw)
        canvas = cv2.GaussianBlur(canvas, (3, 3), 0)
        if noise:                           # OpenCV's generator: 3x faster than numpy's here
            rng = rng or np.random.default_rng(0)
            cv2.setRNGSeed(int(rng.integers(2 ** 31)))
            grain = np.empty(canvas.shape, np.int16)
            cv2.randn(grain, 0.0, float(noise))
            canvas = cv2.add(canvas, grain, dtype=cv2.CV_8U)
        return canvas

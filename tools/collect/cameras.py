"""Pose cameras: any OpenCV capture (index or video file) and a Luxonis OAK-D via ``depthai``.

A camera is a callable returning ``(t_host, gray)`` (``t_host`` on ``time.monotonic()``, the
instant the frame was grabbed) or None when no frame is ready; ``close()`` releases it.
"""
import os
import time

import cv2


class CameraError(RuntimeError):
    """A pose camera that cannot be used; the message names the device."""


class OpenCVCamera:
    """``cv2.VideoCapture`` on a device index (``"0"``) or a video file / URL.

    A file plays at its own frame rate (for replays and tests), stamped as it plays."""

    def __init__(self, spec, clock=time.monotonic):
        self.name = "camera %s" % spec
        source = int(spec) if str(spec).isdigit() else str(spec)
        self.clock = clock
        self.period = None
        self._next = None
        self.cap = cv2.VideoCapture(source)
        if not self.cap.isOpened():
            raise CameraError("%s: cannot be opened (no such device or file, or it is busy)"
                              % self.name)
        if not self.cap.grab():
            self.cap.release()
            raise CameraError("%s: opened but gives no frames" % self.name)
        self.ended = False
        if isinstance(source, str) and os.path.isfile(source):
            fps = self.cap.get(cv2.CAP_PROP_FPS)
            self.period = 1.0 / fps if fps > 0 else 1.0 / 30

    def __call__(self):
        if self.ended:
            time.sleep(0.05)
            return None
        if self.period:
            self._next = (self._next or self.clock()) + self.period
            time.sleep(max(0.0, self._next - self.clock()))
        if not self.cap.grab():
            self.ended = True                # a file ran out, or the device went away
            return None
        t = self.clock()
        ok, img = self.cap.retrieve()
        if not ok:
            return None
        return t, img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)

    def close(self):
        self.cap.release()


class OakDCamera:
    """The OAK-D colour camera (1080p, the published rig's) through the depthai v2 API.

    ``ImgFrame.getTimestamp()`` is on the host's steady clock (depthai syncs the device clock to
    it), which on Linux is ``CLOCK_MONOTONIC``, the clock of ``time.monotonic()``.
    """

    def __init__(self):
        self.name = "OAK-D"
        try:
            import depthai as dai
        except ImportError:
            raise CameraError("OAK-D: the depthai package is not installed (pip install depthai), "
                              "or use --camera INDEX for any OpenCV camera") from None
        pipeline = dai.Pipeline()
        cam = pipeline.create(dai.node.ColorCamera)
        cam.setResolution(dai.ColorCameraProperties.SensorResolution.THE_1080_P)
        out = pipeline.create(dai.node.XLinkOut)
        out.setStreamName("video")
        cam.video.link(out.input)
        try:
            self.device = dai.Device(pipeline)
        except RuntimeError as exc:
            raise CameraError("OAK-D: no device found or it is busy (%s)" % exc) from None
        self.queue = self.device.getOutputQueue(name="video", maxSize=4, blocking=False)

    def __call__(self):
        frame = self.queue.tryGet()
        if frame is None:
            time.sleep(0.002)
            return None
        gray = cv2.cvtColor(frame.getCvFrame(), cv2.COLOR_BGR2GRAY)
        return frame.getTimestamp().total_seconds(), gray

    def close(self):
        self.device.close()


def open_camera(spec=None, oakd=False):
    """An :class:`OakDCamera` with ``oakd``, else an :class:`OpenCVCamera` on ``spec``."""
    return OakDCamera() if oakd else OpenCVCamera(spec)

"""Emulated motion capture for PX4 SIH: SIH's ground truth, with mocap-like noise, as vision.

SIH streams its true state as HIL_STATE_QUATERNION (25 Hz) to 127.0.0.1:(19410+i). The bridge
turns each into an ODOMETRY (frame LOCAL_NED, velocity in LOCAL_NED, position and attitude
covariances set) with Gaussian noise of ``noise_m`` (1 mm by default: a motion-capture system)
on the position, and sends it into PX4 on its low-rate on-board MAVLink port (14280+i), where
EKF2 fuses it as external vision when :data:`VISION_EKF2` is set at boot.

Resolution: HIL_STATE_QUATERNION carries latitude/longitude in 1e-7 degrees (about 1.1 cm
north, less east), altitude in mm and velocity in cm/s; the local position is taken about the
first sample (the vehicle starts at the local origin), so the bridge's own floor is about 0.5 cm
RMS horizontally, above the 1 mm noise.
"""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np

EARTH_RADIUS_M = 6_371_000.0
MAV_FRAME_LOCAL_NED = 1
MAV_ESTIMATOR_TYPE_VISION = 2  # PX4 routes MOCAP (6) to vehicle_mocap_odometry, which EKF2 ignores

#: EKF2 set to fuse vision (position, velocity, yaw) and neither GPS, baro, range finder nor mag.
#: The vision position noise is set near what arrives (2-4 mm against the truth) and the output
#: predictor's time constants to their minimum: with EKF2_EVP_NOISE 0.01 and EKF2_TAU_POS/VEL
#: 0.25 s, vehicle_local_position was 29 mm (RMS) off the truth east and 8 mm north although the
#: fused vision was within 3 mm; with these, 15 mm and 5 mm (one flight each, 0.3 m/s).
VISION_EKF2 = (
    "EKF2_EV_CTRL=15",
    "EKF2_HGT_REF=3",
    "EKF2_GPS_CTRL=0",
    "EKF2_BARO_CTRL=0",
    "EKF2_RNG_CTRL=0",
    "EKF2_MAG_TYPE=5",
    "EKF2_EV_DELAY=0",
    "EKF2_EV_NOISE_MD=1",
    "EKF2_EVP_NOISE=0.003",
    "EKF2_EVV_NOISE=0.05",
    "EKF2_EVA_NOISE=0.02",
    "EKF2_TAU_POS=0.1",
    "EKF2_TAU_VEL=0.1",
)


class MocapBridge:
    """A thread: HIL_STATE_QUATERNION on ``truth_port`` -> noisy ODOMETRY to ``px4_port``."""

    def __init__(self, truth_port: int, px4_port: int, system_id: int, noise_m: float = 0.001):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self._in = mavutil.mavlink_connection(f"udpin:127.0.0.1:{truth_port}")
        self._out = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{px4_port}", source_system=system_id, source_component=197
        )
        self.noise_m = noise_m
        self.sent = 0
        self._rng = np.random.default_rng(1)
        self._origin: tuple[float, float, float] | None = None
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def start(self) -> MocapBridge:
        self._t.start()
        return self

    def _local(self, lat_e7: int, lon_e7: int, alt_mm: int) -> tuple[float, float, float]:
        lat, lon, alt = lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3
        if self._origin is None:
            self._origin = (lat, lon, alt)
        lat0, lon0, alt0 = self._origin
        north = math.radians(lat - lat0) * EARTH_RADIUS_M
        east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        return north, east, -(alt - alt0)

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.is_set():
            m = self._in.recv_match(type="HIL_STATE_QUATERNION", blocking=True, timeout=0.2)
            if m is None:
                continue
            pos = np.array(self._local(m.lat, m.lon, m.alt))
            pos += self._rng.normal(0.0, self.noise_m, 3)
            vel = (m.vx / 100.0, m.vy / 100.0, m.vz / 100.0)
            cov = [float("nan")] * 21
            cov[0] = cov[6] = cov[11] = self.noise_m**2
            cov[15] = cov[18] = cov[20] = 1e-4
            vcov = [float("nan")] * 21
            vcov[0] = vcov[6] = vcov[11] = 0.01**2
            usec = int((time.monotonic() - t0) * 1e6)
            self._out.mav.odometry_send(
                usec, MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_NED,
                *pos, list(m.attitude_quaternion), *vel,
                m.rollspeed, m.pitchspeed, m.yawspeed,
                cov, vcov, 0, MAV_ESTIMATOR_TYPE_VISION, 100,
            )  # fmt: skip
            self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._t.join(2.0)
        self._in.close()
        self._out.close()

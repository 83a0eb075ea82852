"""State-estimate models: what the vehicle (and the mission) believes its state is.

* :class:`MocapEstimate` - motion capture: white noise at the mm level.
* :class:`VioEstimate` - visual-inertial odometry (the paper's T265): a position
  drift d(t) that integrates an Ornstein-Uhlenbeck velocity bias b whose size
  grows with the speed (sigma_b = sigma_0 + sigma_v |v|). The paper saw about
  2 cm of drift at 0.5 m/s and 7 cm at 3 m/s over the 9 s before a grasp; the
  defaults reproduce that (``tests/sim/test_sim_estimate.py``).

Both return plain float tuples; :func:`to_vehicle_state` builds the mission's
:class:`fly.interfaces.VehicleState`. Noise is drawn in blocks from a numpy
``Generator`` (one ``normal`` call per 1000 steps) to keep the 500 Hz loop fast.
"""

from __future__ import annotations

import math

import numpy as np

from .config import EstimateConfig


class _Noise:
    """Standard normal draws in blocks of (n, 9)."""

    def __init__(self, rng: np.random.Generator, block: int = 1000) -> None:
        self.rng = rng
        self.block = block
        self._buf: list[list[float]] = []
        self._i = 0

    def next9(self) -> list[float]:
        if self._i >= len(self._buf):
            self._buf = self.rng.standard_normal((self.block, 9)).tolist()
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return row


class MocapEstimate:
    """Motion capture: p + N(0, sigma_p), v + N(0, sigma_v), attitude + small noise."""

    def __init__(self, cfg: EstimateConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._n = _Noise(rng)
        self.drift = (0.0, 0.0, 0.0)

    def update(self, dt: float, p, v) -> tuple[tuple[float, float, float], tuple[float, float, float], list[float]]:
        """(p_est, v_est, attitude noise rotvec) for the true position/velocity."""
        n = self._n.next9()
        sp, sv, sa = self.cfg.mocap_position_noise_m, self.cfg.mocap_velocity_noise_m_s, self.cfg.attitude_noise_rad
        return ((p[0] + sp * n[0], p[1] + sp * n[1], p[2] + sp * n[2]),
                (v[0] + sv * n[3], v[1] + sv * n[4], v[2] + sv * n[5]),
                [sa * n[6], sa * n[7], sa * n[8]])


class VioEstimate:
    """VIO with speed-dependent drift: d' = b, b an OU process with sigma growing with |v|."""

    def __init__(self, cfg: EstimateConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._n = _Noise(rng)
        self._rng = rng
        self.bias = [0.0, 0.0, 0.0]
        self.drift_m = [0.0, 0.0, 0.0]

    @property
    def drift(self) -> tuple[float, float, float]:
        return tuple(self.drift_m)

    def update(self, dt: float, p, v):
        c = self.cfg
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        sigma = c.vio_bias_sigma_m_s + c.vio_bias_sigma_per_speed * speed
        phi = math.exp(-dt / c.vio_bias_time_constant_s)
        q = sigma * math.sqrt(1.0 - phi * phi)
        n = self._n.next9()
        b, d = self.bias, self.drift_m
        for i in range(3):
            b[i] = phi * b[i] + q * n[i]
            d[i] += b[i] * dt
        sp, sv, sa = c.vio_position_noise_m, c.vio_velocity_noise_m_s, c.attitude_noise_rad
        m = self._n.next9()
        return ((p[0] + d[0] + sp * m[0], p[1] + d[1] + sp * m[1], p[2] + d[2] + sp * m[2]),
                (v[0] + b[0] + sv * m[3], v[1] + b[1] + sv * m[4], v[2] + b[2] + sv * m[5]),
                [sa * n[6], sa * n[7], sa * n[8]])


def make_estimate(cfg: EstimateConfig, rng: np.random.Generator):
    """The estimate model named by ``cfg.mode``."""
    return {"mocap": MocapEstimate, "vio": VioEstimate}[cfg.mode](cfg, rng)

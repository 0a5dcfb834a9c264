"""Ground of a procedural scene: a smooth height field, flat or rolling hills.

The ground is flat, or rolling hills of a few per cent grade, so that ground removal is
tested on terrain that is not one plane in the sensor frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from radar_diffusion_ros.lab.simulator.scene_config import SceneConfig

__all__ = ["Ground", "make_ground"]


@dataclass(frozen=True)
class Ground:
    """Height field z = c + g.xy + sum_i a_i sin(k_i.xy + phi_i): smooth, so Newton converges."""

    offset: float
    grade: np.ndarray  # (2,)
    amp: np.ndarray  # (K,)
    wavevec: np.ndarray  # (K, 2)
    phase: np.ndarray  # (K,)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        z = self.offset + self.grade[0] * x + self.grade[1] * y
        for a, (kx, ky), p in zip(self.amp, self.wavevec, self.phase, strict=True):
            z = z + a * np.sin(kx * x + ky * y + p)
        return z

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        gx = np.full(np.shape(x), self.grade[0])
        gy = np.full(np.shape(x), self.grade[1])
        for a, (kx, ky), p in zip(self.amp, self.wavevec, self.phase, strict=True):
            c = a * np.cos(kx * x + ky * y + p)
            gx = gx + c * kx
            gy = gy + c * ky
        return gx, gy

    def normal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        gx, gy = self.gradient(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def intersect(
        self, origin: np.ndarray, dirs: tuple[np.ndarray, np.ndarray, np.ndarray], max_range: float
    ) -> np.ndarray:
        """Distance along each unit ray (three float32 direction planes) to the ground.

        inf where there is none within ``max_range``. A plane is solved in closed form;
        hills by Newton iteration from the tangent plane under the origin, in float32 with
        each sine's phase split as A + t B (A per scene, B per ray). A result is kept only
        if it converged onto a crossing from above.
        """
        o = np.asarray(origin, dtype=np.float64)
        dx, dy, dz = dirs
        f32 = np.float32
        h0 = o[2] - float(self.height(o[0], o[1]))
        gx0, gy0 = (float(v) for v in self.gradient(o[0], o[1]))
        # Height of the ray above the plane through the origin's ground point with the
        # constant grade only: f_lin(t) = h_lin + t * s_lin.
        h_lin = f32(o[2] - self.offset - self.grade[0] * o[0] - self.grade[1] * o[1])
        s_lin = dz - (f32(self.grade[0]) * dx + f32(self.grade[1]) * dy)
        inf = f32(np.inf)
        if len(self.amp) == 0:
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(s_lin < -1e-7, h_lin / -s_lin, inf)
            return np.where(t <= max_range, t, inf).astype(np.float32)
        A = [
            f32(kx * o[0] + ky * o[1] + p)
            for (kx, ky), p in zip(self.wavevec, self.phase, strict=True)
        ]
        B = [f32(kx) * dx + f32(ky) * dy for kx, ky in self.wavevec]
        amp = [f32(a) for a in self.amp]
        slope0 = dz - (f32(gx0) * dx + f32(gy0) * dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(slope0 < -1e-6, f32(h0) / -slope0, f32(max_range))
        t = np.clip(t, 0, 1.5 * max_range).astype(np.float32)

        def f_and_fp(t):
            f = h_lin + t * s_lin
            fp = s_lin
            for a_i, A_i, B_i in zip(amp, A, B, strict=True):
                arg = A_i + t * B_i
                f = f - a_i * np.sin(arg)
                fp = fp - a_i * B_i * np.cos(arg)
            return f, fp

        for _ in range(4):
            f, fp = f_and_fp(t)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(fp < -1e-7, f / fp, 0)
            t = np.clip(t - step, 0, 1.5 * max_range).astype(np.float32)
        f, fp = f_and_fp(t)
        ok = (np.abs(f) < 3e-3) & (fp < 0) & (t > 0) & (t <= max_range)
        return np.where(ok, t, inf).astype(np.float32)


def make_ground(rng: np.random.Generator, cfg: SceneConfig) -> tuple[Ground, bool]:
    hilly = cfg.terrain == "hilly" or (cfg.terrain == "random" and rng.random() < 0.45)
    grade = rng.normal(0.0, 0.01, 2) if cfg.terrain != "flat" else np.zeros(2)
    if not hilly:
        return Ground(0.0, grade, np.zeros(0), np.zeros((0, 2)), np.zeros(0)), False
    k_count = 3
    wavelength = rng.uniform(90.0, 220.0, k_count)
    angle = rng.uniform(0, 2 * np.pi, k_count)
    k = 2 * np.pi / wavelength
    wavevec = np.column_stack([k * np.cos(angle), k * np.sin(angle)])
    # Share the grade budget between components: sum |a_i k_i| <= hill_grade.
    share = rng.dirichlet(np.ones(k_count))
    amp = cfg.hill_grade * share / k
    phase = rng.uniform(0, 2 * np.pi, k_count)
    return Ground(0.0, grade * 0.5, amp, wavevec, phase), True

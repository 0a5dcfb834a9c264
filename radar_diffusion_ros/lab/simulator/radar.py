"""FRGen21-like automotive radar: sparse detections with Doppler, RCS and multipath.

The radar casts a coarse ray grid over its field of view (keeping the second hit of each
ray), turns hits into candidate scatterers with a class-dependent RCS and a Swerling-like
fluctuation, keeps the strongest candidate per range/azimuth/elevation resolution cell,
and detects cells whose SNR (R^-4 law) clears a threshold. Added on top: returns from
behind a first object (under cars, through foliage), mirror ghosts across building
facades and across the ground, and clutter. Every point keeps its kind (direct, ghost,
clutter, through) and the class of its scatterer, so the truth is known.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.ground import Ground
from radar_diffusion_ros.lab.simulator.primitives import Primitives
from radar_diffusion_ros.lab.simulator.raycast import NO_HIT, RayGrid, _hash_uniform, cast

__all__ = ["RadarConfig", "RadarScan", "radar_grid", "scan_radar"]

# Per class: RCS (dBsm) of compact scatterers, or the backscatter coefficient sigma0 (dB)
# of extended surfaces (whose cell RCS grows with the cell's footprint); and how often a
# ray passes a first object of that class and reaches what is behind it.
_RCS = np.full(len(L.CLASS_NAMES), -20.0)
_PENETRATE = np.zeros(len(L.CLASS_NAMES))
for _c, (_r, _p) in {
    L.GROUND: (-14.0, 0.0),
    L.SIDEWALK: (-12.0, 0.0),
    L.CURB: (-21.0, 0.0),
    L.BUILDING: (-20.0, 0.0),
    L.CAR: (-3.0, 0.22),
    L.PEDESTRIAN: (-19.0, 0.3),
    L.CYCLIST: (-15.0, 0.3),
    L.POLE: (-11.0, 0.15),
    L.TRUNK: (-18.0, 0.1),
    L.FOLIAGE: (-34.0, 0.7),
    L.FENCE: (-18.0, 0.45),
}.items():
    _RCS[_c], _PENETRATE[_c] = _r, _p
_FLAT = np.isin(np.arange(len(L.CLASS_NAMES)), [L.GROUND, L.SIDEWALK])
_WALL = np.isin(np.arange(len(L.CLASS_NAMES)), [L.BUILDING, L.FENCE, L.FOLIAGE])
_STRONG = np.isin(np.arange(len(L.CLASS_NAMES)), [L.CAR, L.CYCLIST, L.PEDESTRIAN, L.POLE])
_BEHIND_OK = np.isin(
    np.arange(len(L.CLASS_NAMES)),
    [L.CAR, L.PEDESTRIAN, L.CYCLIST, L.POLE, L.TRUNK, L.BUILDING, L.FENCE],
)


@dataclass(frozen=True)
class RadarConfig:
    """Field of view, resolution, error model and multipath rates of the radar."""

    az_fov_deg: float = 60.0
    el_fov_deg: float = 15.0
    az_step_deg: float = 0.5  # ray grid
    el_step_deg: float = 1.0
    max_range: float = 100.0
    min_range: float = 1.0
    cell_range: float = 0.4  # range resolution, m
    cell_doppler: float = 0.15  # Doppler resolution, m/s
    cell_az_deg: float = 3.0  # angle sectors that can hold separate peaks
    cell_el_deg: float = 4.0  # elevation beam width (footprint of wall returns)
    peaks_per_cell: int = 1
    cell_el_sector_deg: float = 0.0  # > 0: elevation sectors that hold separate peaks
    cfar_wall_pass: float = 0.4  # detections CFAR keeps along facades, fences, crowns
    cfar_ground_pass: float = 0.08  # ... and on the road surface
    range_sigma: float = 0.08
    az_sigma_deg: float = 0.4
    el_sigma_deg: float = 1.8  # elevation is much worse than azimuth...
    el_outlier_frac: float = 0.2  # ...with heavy tails
    el_outlier_sigma_deg: float = 5.0
    vr_sigma: float = 0.06
    rcs_sigma: float = 5.6  # fluctuation, dB (Rayleigh amplitude)
    # Added to the RCS that detections on flat surfaces (road, sidewalk, ground) report, dB.
    # A diffuse surface at grazing incidence gives the power model's tiny sigma0 x area, but
    # what a real radar detects there and keeps through CFAR are mostly discrete scatterers
    # on it (markings, manhole covers, curbs, joints), of a much larger RCS. Only the
    # attribute: detection and position do not depend on it.
    flat_rcs_offset_db: float = 0.0
    snr_ref_db: float = 67.0  # SNR of a 0 dBsm target at 10 m
    snr_threshold_db: float = 12.0
    el_edge_loss_db: float = 22.0  # two-way antenna gain loss at the elevation FOV edge
    az_edge_loss_db: float = 4.0  # ... and at the azimuth FOV edge
    wall_ghost_prob: float = 0.35
    ground_ghost_prob: float = 0.12
    clutter_rate: float = 12.0  # mean clutter points per scan
    clutter_range_power: float = 1.6  # clutter range ~ u^power: > 1 piles it up near
    stc_db: float = 0.0  # near-range sensitivity loss (STC, high mounts' beam) at 0 m...
    stc_range: float = 15.0  # ...falling linearly to 0 dB at this range
    through_scale: float = 1.0  # multiplies the per-class rates of returns behind objects
    el_shrink: float = 0.0  # elevation estimates pulled towards boresight by this share
    miss_prob: float = 0.0  # share of structure patches the radar never detects
    miss_patch: float = 2.0  # patch size (m): facades miss in pieces, small objects whole
    miss_seed: int = 0  # which ones (static structure misses the same patches all clip)
    min_points: int = 100
    max_points: int = 400


@dataclass
class RadarScan:
    """(N, 7) float32 x, y, z, RCS, v_r, v_r_compensated, time; kind and class per point."""

    points: np.ndarray
    kind: np.ndarray
    label: np.ndarray


@lru_cache(maxsize=4)
def radar_grid(cfg: RadarConfig) -> RayGrid:
    az = np.arange(-cfg.az_fov_deg, cfg.az_fov_deg + 1e-9, cfg.az_step_deg)
    el = np.arange(-cfg.el_fov_deg, cfg.el_fov_deg + 1e-9, cfg.el_step_deg)
    return RayGrid.make(np.radians(el), np.radians(az), wrap=False)


def _snr(rcs_db: np.ndarray, rng_m: np.ndarray, cfg: RadarConfig) -> np.ndarray:
    return cfg.snr_ref_db + rcs_db - 40.0 * np.log10(np.maximum(rng_m, 1.0) / 10.0)


def scan_radar(
    prims: Primitives,
    ground: Ground,
    T_world_radar: np.ndarray,
    v_radar: np.ndarray,
    cfg: RadarConfig,
    rng: np.random.Generator,
    key: int,
) -> RadarScan:
    """One radar scan from pose ``T_world_radar`` moving at world velocity ``v_radar``."""
    grid = radar_grid(cfg)
    hits = cast(grid, T_world_radar, prims, ground, cfg.max_range, key=key, second=True)
    o = T_world_radar[:3, 3]
    R = T_world_radar[:3, :3]
    labels_of = np.concatenate([[L.NONE, L.GROUND], prims.labels()])  # index prim + 2
    vel_of = np.concatenate([np.zeros((2, 3)), prims.velocities()])
    dirs = np.column_stack([a.reshape(-1) for a in (grid.dx, grid.dy, grid.dz)]).astype(np.float64)
    dirs_w = dirs @ R.T
    t1, p1 = hits.t.reshape(-1).astype(np.float64), hits.prim.reshape(-1)
    t2, p2 = hits.t2.reshape(-1).astype(np.float64), hits.prim2.reshape(-1)
    lab1, lab2 = labels_of[p1 + 2], labels_of[p2 + 2]

    # Candidates: first hits, and second hits behind penetrable first objects.
    first = np.isfinite(t1) & (t1 >= cfg.min_range)
    behind = (
        np.isfinite(t2)
        & (p2 != NO_HIT)
        & _BEHIND_OK[lab2]
        & (p1 >= 0)
        & (t2 > t1 + 1.5)  # well behind: not another part of the same object
        & (rng.random(len(t1)) < cfg.through_scale * _PENETRATE[lab1])
    )
    ray = np.concatenate([np.nonzero(first)[0], np.nonzero(behind)[0]])
    dist = np.concatenate([t1[first], t2[behind]])
    prim = np.concatenate([p1[first], p2[behind]])
    lab = labels_of[prim + 2]
    kind = np.concatenate([np.full(first.sum(), L.DIRECT), np.full(behind.sum(), L.THROUGH)])
    if cfg.miss_prob > 0:
        # Missed structures: specular facades, absorbing materials, objects off the beam.
        # Patches of each primitive on a fixed world grid (static primitives keep their index
        # within a clip, so a missed patch stays missed).
        cell = np.floor((o[:2] + dirs_w[ray, :2] * dist[:, None]) / cfg.miss_patch)
        cell = cell.astype(np.int64) & 0xFFFF
        ids = (np.maximum(prim, 0).astype(np.int64) * 65536 + cell[:, 0]) * 65536 + cell[:, 1]
        u = _hash_uniform(ids, cfg.miss_seed)
        seen = (prim < 0) | (u >= cfg.miss_prob)
        ray, dist, prim, lab, kind = ray[seen], dist[seen], prim[seen], lab[seen], kind[seen]
    # Extended surfaces: sigma0 times the cell footprint (flat ground: R dAz dR, weakened
    # at grazing incidence; walls: R dAz x R dEl).
    d_az, d_el = np.radians(cfg.az_step_deg), np.radians(cfg.cell_el_deg)
    grazing = np.abs(dirs_w[ray, 2])
    area = np.where(
        _FLAT[lab],
        dist * d_az * cfg.cell_range * np.maximum(grazing, 1e-3),
        np.where(_WALL[lab], dist * d_az * dist * d_el, 1.0),
    )
    # Mean RCS per candidate (a little jitter decides which ray speaks for a cell).
    rcs = _RCS[lab] + 10.0 * np.log10(area) + rng.normal(0.0, 1.0, len(dist))
    # Penetrating a first object costs power (two-way).
    rcs = np.where(kind == L.THROUGH, rcs - rng.uniform(4.0, 12.0, len(dist)), rcs)
    # Two-way antenna pattern: the array's gain falls off towards the edges of the FOV
    # (strongly in elevation). RCS estimates are gain-compensated; the SNR is not.
    el_ray = grid.elevation[ray // grid.shape[1]] / np.radians(cfg.el_fov_deg)
    az_ray = grid.azimuth[ray % grid.shape[1]] / np.radians(cfg.az_fov_deg)
    gain = -cfg.el_edge_loss_db * el_ray**2 - cfg.az_edge_loss_db * az_ray**2
    gain = gain - cfg.stc_db * np.clip(1.0 - dist / cfg.stc_range, 0.0, 1.0)
    snr = _snr(rcs, dist, cfg) + gain
    pos_w = o + dirs_w[ray] * dist[:, None]
    vel_w = vel_of[prim + 2]

    # A radar resolves range and Doppler; angles are estimated per (range, Doppler) cell
    # and give only a few peaks there. So: the strongest candidate per (range, Doppler,
    # angle sector), then at most ``peaks_per_cell`` of those per (range, Doppler) cell.
    v_true = np.sum((vel_w - v_radar) * dirs_w[ray], axis=1)
    az = grid.azimuth[ray % grid.shape[1]]
    key_rv = np.floor(dist / cfg.cell_range).astype(np.int64) * 1_000_000 + np.floor(
        v_true / cfg.cell_doppler + 100_000
    ).astype(np.int64)
    key = key_rv * 1000 + np.floor((az + np.pi) / np.radians(cfg.cell_az_deg)).astype(np.int64)
    if cfg.cell_el_sector_deg > 0:  # 4D imaging radars also resolve elevation
        el = grid.elevation[ray // grid.shape[1]]
        key = (
            key * 256
            + np.floor((el + np.pi / 2) / np.radians(cfg.cell_el_sector_deg)).astype(np.int64) % 256
        )
    best = _top_per_group(key, snr, 1)
    best = best[_top_per_group(key_rv[best], snr[best], cfg.peaks_per_cell)]
    # The cell's return fluctuates as a whole (Swerling-like), after selection.
    fluct = rng.normal(0.0, cfg.rcs_sigma, len(best))
    rcs[best] += fluct
    snr[best] += fluct
    # CFAR compares a cell with its neighbours: along extended surfaces (facades, ground)
    # the neighbours are bright too, so most of their cells are masked.
    keep_prob = np.where(
        _FLAT[lab[best]], cfg.cfar_ground_pass, np.where(_WALL[lab[best]], cfg.cfar_wall_pass, 1.0)
    )
    masked = rng.random(len(best)) >= keep_prob
    passed = (snr[best] >= cfg.snr_threshold_db) & ~masked
    det = best[passed]
    spare = best[~passed]

    pts_w = [pos_w[det]]
    vels = [vel_w[det]]
    kinds = [kind[det]]
    labs = [lab[det]]
    snrs = [snr[det]]
    rcss = [rcs[det]]

    # Multipath ghosts of strong direct scatterers.
    strong = det[(kind[det] == L.DIRECT) & _STRONG[lab[det]] & (dist[det] < 60.0)]
    for g_pos, g_vel, g_kind, src in (
        _wall_ghosts(prims, o, pos_w[strong], vel_w[strong], cfg, rng),
        _ground_ghosts(ground, pos_w[strong], vel_w[strong], dist[strong], cfg, rng),
    ):
        if len(g_pos):
            s = strong[src]
            drop = rng.uniform(3.0, 10.0, len(s))
            pts_w.append(g_pos)
            vels.append(g_vel)
            kinds.append(np.full(len(s), g_kind))
            labs.append(lab[s])
            snrs.append(snr[s] - drop)
            rcss.append(rcs[s] - drop)

    # Clutter: no scatterer behind it, near-static Doppler.
    n_clutter = rng.poisson(cfg.clutter_rate)
    if n_clutter:
        r = 1.5 + (cfg.max_range * 0.8) * rng.random(n_clutter) ** cfg.clutter_range_power
        a = np.radians(rng.uniform(-cfg.az_fov_deg, cfg.az_fov_deg, n_clutter))
        e = np.radians(np.clip(rng.normal(0.0, 5.0, n_clutter), -cfg.el_fov_deg, cfg.el_fov_deg))
        d_s = np.column_stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        pts_w.append(o + (d_s * r[:, None]) @ R.T)
        vels.append(rng.normal(0.0, 0.4, (n_clutter, 3)) * np.array([1.0, 1.0, 0.2]))
        kinds.append(np.full(n_clutter, L.CLUTTER))
        labs.append(np.full(n_clutter, L.NONE))
        c_rcs = rng.normal(-32.0, 8.0, n_clutter)
        rcss.append(c_rcs)
        snrs.append(np.full(n_clutter, cfg.snr_threshold_db + 0.5))

    P = np.concatenate(pts_w)
    V = np.concatenate(vels)
    K = np.concatenate(kinds)
    C = np.concatenate(labs)
    S = np.concatenate(snrs)
    Q = np.concatenate(rcss)
    # Keep the count in the range real scans show.
    if len(P) > cfg.max_points:
        keep = np.sort(np.argsort(-S, kind="stable")[: cfg.max_points])
        P, V, K, C, S, Q = P[keep], V[keep], K[keep], C[keep], S[keep], Q[keep]
    if len(P) < cfg.min_points and len(spare):
        extra = spare[np.argsort(-snr[spare], kind="stable")[: cfg.min_points - len(P)]]
        P = np.concatenate([P, pos_w[extra]])
        V = np.concatenate([V, vel_w[extra]])
        K = np.concatenate([K, kind[extra]])
        C = np.concatenate([C, lab[extra]])
        Q = np.concatenate([Q, rcs[extra]])
    return _measure(P, V, K, C, Q, T_world_radar, v_radar, cfg, rng)


def _top_per_group(key: np.ndarray, score: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` highest-scoring entries of each key group."""
    order = np.lexsort((-score, key))
    sk = key[order]
    start = np.ones(len(order), dtype=bool)
    start[1:] = sk[1:] != sk[:-1]
    pos = np.arange(len(order))
    rank = pos - np.maximum.accumulate(np.where(start, pos, 0))
    return order[rank < k]


def _measure(P, V, K, C, Q, T_world_radar, v_radar, cfg: RadarConfig, rng) -> RadarScan:
    """Noisy polar measurement of world points, Doppler, and the FOV the radar reports."""
    R = T_world_radar[:3, :3]
    o = T_world_radar[:3, 3]
    rel = P - o
    rng_true = np.linalg.norm(rel, axis=1)
    u_w = rel / np.maximum(rng_true, 1e-9)[:, None]
    p_s = rel @ R  # radar frame
    az = np.arctan2(p_s[:, 1], p_s[:, 0])
    el = np.arcsin(np.clip(p_s[:, 2] / np.maximum(rng_true, 1e-9), -1.0, 1.0))
    n = len(P)
    r_m = rng_true + rng.normal(0.0, cfg.range_sigma, n)
    az_m = az + np.radians(rng.normal(0.0, cfg.az_sigma_deg, n))
    el_sig = np.where(
        rng.random(n) < cfg.el_outlier_frac, cfg.el_outlier_sigma_deg, cfg.el_sigma_deg
    )
    # A small vertical aperture biases elevation peaks towards boresight.
    el_m = (1.0 - cfg.el_shrink) * el + np.radians(rng.normal(0.0, 1.0, n) * el_sig)
    u_s = np.column_stack([np.cos(el_m) * np.cos(az_m), np.cos(el_m) * np.sin(az_m), np.sin(el_m)])
    v_r = np.sum((V - v_radar) * u_w, axis=1) + rng.normal(0.0, cfg.vr_sigma, n)
    # Micro-Doppler of limbs and wheels.
    v_r += np.where(np.isin(C, [L.PEDESTRIAN, L.CYCLIST]), rng.normal(0.0, 0.35, n), 0.0)
    v_rc = v_r + (u_s @ R.T) @ v_radar
    inside = (
        (np.abs(az_m) <= np.radians(cfg.az_fov_deg))
        & (np.abs(el_m) <= np.radians(cfg.el_fov_deg))
        & (r_m >= cfg.min_range)
        & (r_m <= cfg.max_range)
    )
    pts = np.zeros((n, 7), dtype=np.float32)
    pts[:, :3] = u_s * r_m[:, None]
    pts[:, 3] = Q + np.where(_FLAT[C], cfg.flat_rcs_offset_db, 0.0) + rng.normal(0.0, 1.0, n)
    pts[:, 4] = v_r
    pts[:, 5] = v_rc
    idx = np.nonzero(inside)[0]
    return RadarScan(pts[idx], K[idx].astype(np.uint8), C[idx].astype(np.uint8))


def _building_faces(prims: Primitives, o: np.ndarray, max_dist: float):
    """Facade planes facing the radar: (point, normal, in-plane axis, half length, z span)."""
    b = prims.boxes
    sel = np.nonzero(b.label == L.BUILDING)[0]
    if len(sel) == 0:
        return None
    c, ax, half = b.center[sel], b.axes[sel], b.half[sel]
    p_l = np.einsum("bji,bj->bi", ax, o - c)
    out = np.abs(p_l[:, :2]) - half[:, :2]
    j = np.argmax(out, axis=1)
    ok = (out.max(axis=1) > 0.5) & (out.max(axis=1) < max_dist)
    if not ok.any():
        return None
    i = np.nonzero(ok)[0]
    j = j[i]
    sign = np.sign(p_l[i, j])
    normal = ax[i, :, j] * sign[:, None]
    point = c[i] + normal * half[i, j][:, None]
    other = 1 - j
    along = ax[i, :, other]
    return point, normal, along, half[i, other], c[i], half[i, 2], ax[i, :, 2]


def _wall_ghosts(prims, o, X, V, cfg: RadarConfig, rng):
    """Mirror images across facades: radar -> wall -> object -> wall -> radar."""
    empty = (np.zeros((0, 3)), np.zeros((0, 3)), L.GHOST_WALL, np.zeros(0, dtype=np.int64))
    faces = _building_faces(prims, o, 60.0)
    if faces is None or len(X) == 0:
        return empty
    point, normal, along, half_len, center, half_z, up = faces
    # Pairs (scatterer, facade).
    xi, fi = np.meshgrid(np.arange(len(X)), np.arange(len(point)), indexing="ij")
    xi, fi = xi.ravel(), fi.ravel()
    n = normal[fi]
    h = np.sum((X[xi] - point[fi]) * n, axis=1)
    G = X[xi] - 2.0 * h[:, None] * n
    dG = G - o
    denom = np.sum(dG * n, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sum((point[fi] - o) * n, axis=1) / denom
    W = o + s[:, None] * dG
    rel = W - center[fi]
    ok = (
        (h > 0.3)
        & (s > 0)
        & (s < 1)
        & (np.abs(np.sum(rel * along[fi], axis=1)) <= half_len[fi])
        & (np.abs(np.sum(rel * up[fi], axis=1)) <= half_z[fi])
        & (np.linalg.norm(dG, axis=1) < cfg.max_range)
        & (rng.random(len(xi)) < cfg.wall_ghost_prob)
    )
    k = np.nonzero(ok)[0]
    v = V[xi[k]]
    nk = n[k]
    v_g = v - 2.0 * np.sum(v * nk, axis=1)[:, None] * nk
    return G[k], v_g, L.GHOST_WALL, xi[k]


def _ground_ghosts(ground: Ground, X, V, dist, cfg: RadarConfig, rng):
    """Images below the road: radar -> ground -> object and back."""
    ok = (dist < 40.0) & (rng.random(len(X)) < cfg.ground_ghost_prob)
    k = np.nonzero(ok)[0]
    if len(k) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), L.GHOST_GROUND, k
    G = X[k].copy()
    G[:, 2] = 2.0 * ground.height(G[:, 0], G[:, 1]) - G[:, 2]
    v = V[k].copy()
    v[:, 2] = -v[:, 2]
    return G, v, L.GHOST_GROUND, k

"""A small radiance field in torch (host side): one field per env, fitted to its views.

The radiance-field planners (:mod:`nbvtai.policies.radiance`) need, per scene, a field that is optimised
further after every view and that says how uncertain it is along any ray. The paper's baselines used
TensoRF on a GPU. Two fields of that family run here (``RadianceFieldConfig.kind``): 'grid', the simplest
(DVGO/Plenoxels-style dense voxel grids: a density grid and a ``channels``-channel colour grid of
``resolution``^3 cells each over the scene's box, sampled trilinearly with
``torch.nn.functional.grid_sample``), and 'vm', TensoRF's vector-matrix factorisation (Chen et al. 2022):
each quantity a sum over ``vm_rank`` components of a plane times a line along the third axis, for the three
axes, at ``resolution`` cells per side, the colour's components mapped to the channels by a learned basis.
Both are rendered by standard volume
rendering (NeRF's quadrature, Mildenhall et al. 2020; density = exp(grid value), Instant-NGP's
activation, so that Adam's steps scale the density and a surface becomes opaque in tens of steps), and
fitted to the images alone (RGB-only, as the baselines are: no depth is used) by Adam on the photometric
squared error plus two priors (:class:`RadianceFieldConfig`).

Two facts of the simulator bound the field instead of being learned: its box (the building's bounding box
plus :data:`FIELD_MARGIN_M`, from the ground up) and the ground plane z = 0. A ray marches through the box
up to where it leaves the box or meets the ground; the transmittance left there ends on the ground (a
learned ground colour) or in the sky (a learned sky colour) beyond. So the ray termination distribution
has ``samples_per_ray + 1`` bins (the samples and the end) that sum to one.

All N fields of a batch are one tensor each, so one ``grid_sample`` serves every env of a step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

FIELD_MARGIN_M = 0.5
"""Margin (metres) added around the building's bounding box on every side but the ground, as the occupancy grid's."""
SKY_DEPTH_M = 50.0
"""Distance (metres) given to the sky bin in the expected depth: the camera's far plane (``camera.far_m``)."""


@dataclass
class RadianceFieldConfig:
    """Size and fitting schedule of the per-scene radiance field (the defaults keep a view near a second on 2 cores).

    Attributes:
        kind: 'vm' (TensoRF's vector-matrix factorisation; the module docstring) or 'grid' (dense voxel grids).
            'vm' is the default, chosen on the first 8 val houses: uncertainty-nerf scored 87.09 % AUC with it
            and 85.97 % with the grid, both at 100/m, at about 2.6 times the grid's wall time
            (results/radiance/val/).
        vm_rank: components of each of the three plane-line pairs of a 'vm' field, for the density and for the
            colour alike (TensoRF's 16 and 48 on a GPU; fewer keep a CPU's fit near a second per view).
        vm_learning_rate: Adam's step on a 'vm' field's planes and lines (TensoRF's 0.02; its colour basis
            takes a tenth of it).
        vm_tv_weight: weight of the total variation of a 'vm' field's density planes and lines in the loss (a
            'grid' field's is ``density_tv_weight``). On the toy box of tests/test_radiance.py (8 views, 300
            iterations, rank 8) its held-out depth error was 0.54 m at 1e-3, 0.40 m at 1e-2 (median 0.22, the
            grid's 0.26) and 0.49 m at 3e-2; ranks 4, 8 and 16 and steps of 0.02 and 0.05 were alike.
        resolution: cells per axis of the density and the colour grids (48^3: 0.35 x 0.35 x 0.19 m cells
            over a 16 x 16 x 9 m house box).
        channels: colour channels (1: the grayscale view; 3 for RGB views).
        samples_per_ray: stratified samples per ray between the box entry and the ray's end in the box.
        rays_per_iteration: rays per env in each Adam iteration, drawn uniformly from all pixels of all views.
        first_iterations: Adam iterations after the first view of an episode (a field from scratch).
        iterations_per_view: Adam iterations after every later view (warm-started from the previous field).
        learning_rate: Adam's step on the raw grids (dense grids take large steps, as DVGO's 0.1).
        uncertainty_side: a candidate's uncertainty is averaged over side x side rays across its field of view.
        density_tv_weight: weight of the total variation of the log-density grid in the loss (DVGO's
            regulariser; 1e-3 halved the toy box's depth error, a few views leave much of the grid loose).
        ray_entropy_weight: weight of the mean termination entropy of the training rays in the loss (InfoNeRF's
            ray entropy prior, Kim et al. 2022): seen surfaces sharpen while unseen space keeps its spread
            weights, which is what makes the entropy an uncertainty. Without it a seen face of the toy box kept
            3.2 nats after 150 iterations, as much as an unseen one; 2e-3 gives 2.2 against 3.0 (box rays)
            and costs 0.05 m of the toy box's depth error; 1e-2 gave 0.9 against 2.9 but doubled that error.
        torch_threads: torch threads while fitting and rendering (restored after); None: torch's own count (the
            machine's cores). On an idle 2-core machine two threads evaluated 6 views of the first 8 val houses
            in 60.5 s against 81.9 s with one, to the same AUC; on cores busy with another job (a training beside
            the evaluation) two ran 7 x slower than one, so set 1 there.
        sh_degree: degree of the spherical harmonics of each cell's colour (Plenoxels' view dependence): 0, one
            colour seen alike from every direction; 1 or 2, (degree + 1)^2 coefficients per channel, so that a
            cell can look brighter from one side than another. The renderer's headlight shading makes a face's
            gray depend on the angle it is seen at, which a view-independent colour can only average.
        initial_density_per_m: density (1/m) of every cell before any view. The views carve the free space
            (rays that see the ground or the sky through it) and unseen space keeps this density, which is
            what makes its rays uncertain: they spread their weight over the box (a geometric distribution)
            where seen surfaces put it into one or two samples. At 1/m the toy box's depth was best (started
            nearly empty, 0.15/m, a texture-less face in front of the uniform ground was fitted as a
            half-transparent blend of the two and its expected depth came out 0.5-1 m too far). The planners
            want more: on the first 8 val houses uncertainty-nerf's AUC rose with it from 0.1 to 100/m
            (results/radiance/val/, docs/studies/radiance.md), so 100/m is the default: unseen space is
            opaque at its first sample, and a candidate's entropy comes from the space its views have carved
            only in part.
    """

    kind: str = "vm"
    resolution: int = 48
    channels: int = 1
    samples_per_ray: int = 48
    rays_per_iteration: int = 1024
    first_iterations: int = 150
    iterations_per_view: int = 60
    learning_rate: float = 0.1
    uncertainty_side: int = 12
    density_tv_weight: float = 1e-3
    ray_entropy_weight: float = 2e-3
    torch_threads: int | None = None
    sh_degree: int = 0
    initial_density_per_m: float = 100.0
    vm_rank: int = 8
    vm_learning_rate: float = 0.02
    vm_tv_weight: float = 1e-2


SH_DEGREES = (0, 1, 2)
"""Degrees of :func:`sh_basis`."""


def sh_basis(directions: torch.Tensor, degree: int) -> torch.Tensor:
    """Real spherical harmonics up to ``degree`` (0-2) of unit directions (..., 3): (..., (degree + 1)^2).

    The orthonormal real basis (as Plenoxels and 3D Gaussian splatting use) divided by its constant term
    (0.282...), so that the degree-0 basis is 1 and a field of degree 0 is the view-independent colour grid
    it was before view dependence existed, to the bit.
    """
    x, y, z = directions[..., 0], directions[..., 1], directions[..., 2]
    terms = [torch.full_like(x, 0.28209479177387814)]
    if degree >= 1:
        terms += [0.4886025119029199 * y, 0.4886025119029199 * z, 0.4886025119029199 * x]
    if degree >= 2:
        terms += [
            1.0925484305920792 * x * y,
            1.0925484305920792 * y * z,
            0.31539156525252005 * (3.0 * z * z - 1.0),
            1.0925484305920792 * x * z,
            0.5462742152960396 * (x * x - y * y),
        ]
    return torch.stack(terms, dim=-1) / 0.28209479177387814


def ray_box_interval(
    origins: torch.Tensor, directions: torch.Tensor, bounds: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Entry and exit distances (slab test) of rays ``(N, R, 3)`` (unit directions) through boxes ``(N, 2, 3)``.

    The entry is clamped at 0 (a camera inside the box starts there); a ray that misses has exit <= entry.
    """
    inverse = 1.0 / torch.where(directions.abs() < 1e-9, torch.full_like(directions, 1e-9), directions)
    t0 = (bounds[:, None, 0] - origins) * inverse
    t1 = (bounds[:, None, 1] - origins) * inverse
    near = torch.minimum(t0, t1).amax(dim=-1).clamp(min=0.0)
    far = torch.maximum(t0, t1).amin(dim=-1)
    return near, far


def ground_distance(origins: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """Distance along unit rays to the ground plane z = 0; infinity for rays that never reach it."""
    down = directions[..., 2] < -1e-9
    t = -origins[..., 2] / torch.where(down, directions[..., 2], torch.full_like(directions[..., 2], -1.0))
    return torch.where(down & (t > 0), t, torch.full_like(t, math.inf))


@contextmanager
def torch_threads(count: int | None) -> Iterator[None]:
    """Run the block with ``count`` torch threads, then restore the previous count (None: leave torch's count)."""
    if count is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def total_variation(grid: torch.Tensor) -> torch.Tensor:
    """Mean squared difference of neighbouring cells of grids (N, C, ...) over each of their spatial axes (an
    axis of one cell adds nothing)."""
    total = grid.new_zeros(())
    for axis in range(2, grid.dim()):
        if grid.shape[axis] > 1:
            total = total + torch.diff(grid, dim=axis).square().mean()
    return total


FIELD_KINDS = ("grid", "vm")
"""The fields of :class:`RadianceFieldConfig` ``kind``."""

_VM_PLANES = ((0, 1), (0, 2), (1, 2))
"""The (u, v) coordinate axes (x 0, y 1, z 2) of the vector-matrix factorisation's three planes; each pairs with
a line along the remaining axis (2, 1, 0)."""


def vm_features(factors: list[torch.Tensor], normalised: torch.Tensor) -> torch.Tensor:
    """TensoRF's vector-matrix features (N, 3 R, R', S) at points (N, R', S, 3) in [-1, 1]^3: for each plane
    (axes u, v) and the line along the third axis w, component r's plane value at (u, v) times its line value
    at w (bilinear and linear interpolation); ``factors`` the three planes (N, R, r, r) then the three lines
    (N, R, r, 1)."""
    parts = []
    for (u, v), plane, line in zip(_VM_PLANES, factors[:3], factors[3:]):
        w = 3 - u - v
        # grid_sample's (x, y) indexes (width, height): the plane's last axis is u, the line's rows are w.
        at_plane = F.grid_sample(plane, normalised[..., [u, v]], mode="bilinear", padding_mode="border",
                                 align_corners=True)  # fmt: skip
        along = torch.stack([torch.zeros_like(normalised[..., w]), normalised[..., w]], dim=-1)
        at_line = F.grid_sample(line, along, mode="bilinear", padding_mode="border", align_corners=True)
        parts.append(at_plane * at_line)  # (N, R, R', S)
    return torch.cat(parts, dim=1)


class RadianceField:
    """N independent explicit-grid radiance fields, one per env, over boxes ``bounds`` (N, 2, 3) metres.

    Views are added as rays (origins and unit directions) with their pixel colours in [0, 1]; :meth:`fit`
    runs Adam iterations on random rays of all views so far; :meth:`render` gives colour, expected depth
    and the entropy of the ray termination distribution of any rays.
    """

    def __init__(
        self, bounds: np.ndarray, config: RadianceFieldConfig | None = None, generator: torch.Generator | None = None
    ):
        self.config = config or RadianceFieldConfig()
        self.bounds = torch.as_tensor(np.asarray(bounds, np.float32))
        self.generator = generator or torch.Generator().manual_seed(0)
        n, r, c = self.bounds.shape[0], self.config.resolution, self.config.channels
        if self.config.sh_degree not in SH_DEGREES:
            raise ValueError(f"sh_degree must be one of {SH_DEGREES}, got {self.config.sh_degree}")
        if self.config.kind not in FIELD_KINDS:
            raise ValueError(f"kind must be one of {', '.join(FIELD_KINDS)}, got {self.config.kind!r}")
        k = (self.config.sh_degree + 1) ** 2
        self.sky = torch.zeros((n, c)).requires_grad_()
        self.ground = torch.zeros((n, c)).requires_grad_()
        if self.config.kind == "grid":
            # Layout (N, channels, z, y, x): grid_sample's coordinate (u, v, w) indexes (x, y, z).
            self.density = torch.full((n, 1, r, r, r), math.log(self.config.initial_density_per_m)).requires_grad_()
            # Colour logits: K spherical-harmonic coefficients per channel, all 0 (sigmoid(0): mid grey).
            self.colour = torch.zeros((n, c * k, r, r, r)).requires_grad_()
            groups = [{"params": [self.density, self.colour, self.sky, self.ground]}]
            # What the total-variation prior smooths: the log-density grid (a 'vm' field: its density factors).
            self.smoothed: list[torch.Tensor] = [self.density]
        else:
            rank = self.config.vm_rank
            # Three planes (N, R, r, r) and three lines (N, R, r, 1) per quantity, TensoRF's small random start:
            # the density's sum starts near 0, so the field starts at initial_density_per_m as the grid does.
            def factors() -> list[torch.Tensor]:
                made = [0.1 * torch.randn((n, rank, r, r), generator=self.generator) for _ in range(3)]
                made += [0.1 * torch.randn((n, rank, r, 1), generator=self.generator) for _ in range(3)]
                return [tensor.requires_grad_() for tensor in made]

            self.density_factors, self.colour_factors = factors(), factors()
            # The colour basis: 3 R features to K coefficients per channel (zeros: mid grey at the start).
            self.colour_basis = torch.zeros((n, c * k, 3 * rank)).requires_grad_()
            groups = [
                {"params": self.density_factors + self.colour_factors, "lr": self.config.vm_learning_rate},
                {"params": [self.colour_basis], "lr": self.config.vm_learning_rate / 10.0},
                {"params": [self.sky, self.ground]},
            ]
            self.smoothed = self.density_factors
        self.optimizer = torch.optim.Adam(groups, lr=self.config.learning_rate)
        self.origins = torch.zeros((n, 0, 3))
        self.directions = torch.zeros((n, 0, 3))
        self.colours = torch.zeros((n, 0, c))

    @property
    def num_rays(self) -> int:
        """Training rays per env (all pixels of all views added)."""
        return int(self.origins.shape[1])

    def add_views(self, origins: np.ndarray, directions: np.ndarray, colours: np.ndarray) -> None:
        """Add training rays: ``origins``, ``directions`` (N, P, 3) (normalised here), ``colours`` (N, P, C), 0..1."""
        directions = torch.as_tensor(np.asarray(directions, np.float32))
        directions = directions / directions.norm(dim=-1, keepdim=True)
        self.origins = torch.cat([self.origins, torch.as_tensor(np.asarray(origins, np.float32))], dim=1)
        self.directions = torch.cat([self.directions, directions], dim=1)
        self.colours = torch.cat([self.colours, torch.as_tensor(np.asarray(colours, np.float32))], dim=1)

    def fit(self, iterations: int) -> float:
        """Run ``iterations`` Adam steps on random training rays (jittered samples); return the last loss."""
        cfg = self.config
        n = self.bounds.shape[0]
        rows = torch.arange(n)[:, None]
        loss_value = float("nan")
        with torch_threads(cfg.torch_threads):
            for _ in range(int(iterations)):
                pick = torch.randint(0, self.num_rays, (n, cfg.rays_per_iteration), generator=self.generator)
                out = self._render(self.origins[rows, pick], self.directions[rows, pick], jitter=True)
                loss = F.mse_loss(out["colour"], self.colours[rows, pick])
                if cfg.ray_entropy_weight > 0.0:
                    loss = loss + cfg.ray_entropy_weight * out["entropy"].mean()
                tv_weight = cfg.density_tv_weight if cfg.kind == "grid" else cfg.vm_tv_weight
                if tv_weight > 0.0:
                    loss = loss + tv_weight * sum(total_variation(f) for f in self.smoothed)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                loss_value = float(loss.detach())
        return loss_value

    @torch.no_grad()
    def render(
        self, origins: np.ndarray | torch.Tensor, directions: np.ndarray | torch.Tensor, chunk: int = 8192
    ) -> dict[str, torch.Tensor]:
        """Colour (N, R, C), expected depth (N, R) in metres along the ray and termination entropy (N, R) in
        nats of rays (N, R, 3) (origins and directions; samples at the strata's midpoints)."""
        origins = torch.as_tensor(np.asarray(origins, np.float32)) if not torch.is_tensor(origins) else origins
        directions = (
            torch.as_tensor(np.asarray(directions, np.float32)) if not torch.is_tensor(directions) else directions
        )
        directions = directions / directions.norm(dim=-1, keepdim=True)
        with torch_threads(self.config.torch_threads):
            parts = [
                self._render(origins[:, s : s + chunk], directions[:, s : s + chunk], jitter=False)
                for s in range(0, origins.shape[1], chunk)
            ]
        return {key: torch.cat([p[key] for p in parts], dim=1) for key in parts[0]}

    def _sample(self, normalised: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Log density (N, R, S) and colour logits (N, C * K, R, S) of the field at points (N, R, S, 3) in [-1, 1]^3."""
        if self.config.kind == "grid":
            grids = torch.cat([self.density, self.colour], dim=1)
            sampled = F.grid_sample(grids, normalised[:, None], mode="bilinear", padding_mode="border",
                                    align_corners=True)[:, :, 0]  # fmt: skip
            return sampled[:, 0], sampled[:, 1:]
        log_sigma = math.log(self.config.initial_density_per_m) + vm_features(self.density_factors, normalised).sum(1)
        features = vm_features(self.colour_factors, normalised)  # (N, 3 R, R', S)
        return log_sigma, torch.einsum("nkf,nfrs->nkrs", self.colour_basis, features)

    def _render(self, origins: torch.Tensor, directions: torch.Tensor, jitter: bool) -> dict[str, torch.Tensor]:
        """Volume rendering of rays (N, R, 3) (unit directions) through the fields and on to the ground or the sky."""
        cfg = self.config
        s = cfg.samples_per_ray
        near, far = ray_box_interval(origins, directions, self.bounds)
        to_ground = ground_distance(origins, directions)
        end = torch.minimum(far, to_ground)
        length = (end - near).clamp(min=0.0)  # 0: the ray misses the box, all weight goes to its end
        offsets = torch.rand(*near.shape, s, generator=self.generator) if jitter else torch.full((*near.shape, s), 0.5)
        step = length / s  # (N, R)
        t = near[..., None] + (torch.arange(s, dtype=torch.float32) + offsets) * step[..., None]  # (N, R, S)
        points = origins[..., None, :] + t[..., None] * directions[..., None, :]  # (N, R, S, 3)
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        normalised = 2.0 * (points - low[:, None, None]) / (high - low)[:, None, None] - 1.0
        log_sigma, logits = self._sample(normalised)  # (N, R, S), (N, C * K, R, S)
        sigma = torch.exp(log_sigma)  # (N, R, S), 1/m
        k = (cfg.sh_degree + 1) ** 2
        coefficients = logits.reshape(logits.shape[0], cfg.channels, k, *logits.shape[2:])  # (N, C, K, R, S)
        basis = sh_basis(directions, cfg.sh_degree)  # (N, R, K): one direction per ray
        rgb = torch.sigmoid(torch.einsum("nckrs,nrk->nrsc", coefficients, basis))  # (N, R, S, C)
        alpha = 1.0 - torch.exp(-sigma * step[..., None])
        transmittance = torch.cumprod(torch.cat([torch.ones_like(alpha[..., :1]), 1.0 - alpha + 1e-10], dim=-1), dim=-1)
        weights = alpha * transmittance[..., :-1]  # (N, R, S)
        remaining = transmittance[..., -1]  # (N, R): what reaches the ray's end (ground or sky)
        hits_ground = torch.isfinite(to_ground)
        end_colour = torch.where(
            hits_ground[..., None], torch.sigmoid(self.ground)[:, None], torch.sigmoid(self.sky)[:, None]
        )
        colour = (weights[..., None] * rgb).sum(dim=2) + remaining[..., None] * end_colour
        end_depth = torch.where(hits_ground, to_ground, torch.full_like(to_ground, SKY_DEPTH_M))
        depth = (weights * t).sum(dim=-1) + remaining * end_depth
        bins = torch.cat([weights, remaining[..., None]], dim=-1).clamp(min=1e-12)
        entropy = -(bins * torch.log(bins)).sum(dim=-1)
        return {"colour": colour, "depth": depth, "entropy": entropy}

"""Radiance-field next-best-view planners: uncertainty-guided (Lee et al., RA-L 2022) and ActiveRMap.

Both follow the supplement's set-up (section 1.3): per scene, 100 candidate views on the hemisphere
(:func:`nbvtai.policies.baselines.candidate_angles`, the greedy planners' set) and a radiance field that is
optimised further after every view on all the views so far (:mod:`nbvtai.policies.radiance_field`: TensoRF's
vector-matrix factorisation in torch on the CPU, as the paper's TensoRF on a GPU, or dense voxel grids).
The training images are the env's grayscale views (one colour channel; the field takes more) with their
poses; no depth is used, as the baselines are RGB-only.

Uncertainty of a candidate: Lee et al.'s ray-based volumetric uncertainty, the entropy of the ray
termination distribution (the volume-rendering weights along the ray, with the weight that reaches the
ground or the sky as the last bin), averaged over ``uncertainty_side``^2 rays spread over the candidate's
field of view. A ray into space that no view has explained spreads its weight (high entropy); a ray
through carved free space onto a fitted surface puts it into one or two samples (low entropy).

ActiveRMap (Zhan et al. 2022), "discrete (free)": the same field and candidates, the next view chosen by
ActiveRMap's objective without its collision term (the candidates are collision-free): the uncertainty
minus :data:`ACTIVERMAP_TRAVEL_WEIGHT_PER_M` times the distance from the drone's pose to the candidate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from nbvtai.geometry.camera import pixel_directions
from nbvtai.policies.baselines import GreedyCandidatePlanner
from nbvtai.policies.radiance_field import FIELD_MARGIN_M, RadianceField, RadianceFieldConfig

if TYPE_CHECKING:
    from nbvtai.policies.base import GroundTruth, PolicyEnv

ACTIVERMAP_TRAVEL_WEIGHT_PER_M = 1e-4
"""Weight of ActiveRMap's travel term, nats of mean ray entropy per metre of the move. ActiveRMap adds the
path length to its uncertainty objective with a weight on its own loss scale, which does not carry over to
this field, so it was chosen on the first 8 val houses with the default field (TensoRF's, 100/m), whose
candidates' entropies stay below about 0.12 nats, the best ten within 0.02-0.06 of each other, for moves of up to
24 m: among 1e-4, 3e-4, 1e-3, 3e-3 and 5e-3 the AUC fell as the weight rose (86.57 % to 80.63 %) and so did the
path (198 m to 109 m), against 87.09 % and 305 m without the term (uncertainty-nerf;
results/radiance/val/activermap/)."""


def field_bounds(env: PolicyEnv) -> np.ndarray:
    """(N, 2, 3) box of each env's field, metres: its building's bounding box plus FIELD_MARGIN_M, from z = 0."""
    bounds = env.building_bounds.copy()
    bounds[:, 0] -= FIELD_MARGIN_M
    bounds[:, 1] += FIELD_MARGIN_M
    bounds[:, 0, 2] = 0.0
    return bounds


def view_rays(poses: np.ndarray, side: int, fov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions (N, V * side^2, 3) of the pixel rays of views ``poses`` (N, V, 5), side x side pixels."""
    directions = pixel_directions(poses, side, side, fov_deg)  # (N, V, side, side, 3)
    origins = np.broadcast_to(np.asarray(poses, np.float64)[:, :, None, None, :3], directions.shape)
    n = directions.shape[0]
    return origins.reshape(n, -1, 3), directions.reshape(n, -1, 3)


class UncertaintyGuidedPlanner(GreedyCandidatePlanner):
    """Uncertainty-guided next-best view (Lee et al. 2022): the candidate whose rays the field is least sure of.

    Each step adds the views just taken (every drone's) to each env's field, fits it further
    (``first_iterations`` Adam steps after the first view of an episode, ``iterations_per_view`` after the
    others, warm-started) and scores every candidate by its mean ray termination entropy. Ray sampling
    draws from a torch generator seeded by :meth:`reset`, so an evaluation with a seed is reproducible; the
    planner is not ``stochastic`` (the supplement reports it from one seed, as the other non-random planners).

    Args:
        field: size and fitting schedule of the radiance field (:class:`RadianceFieldConfig`, or a mapping of
            its keywords).
        **kwargs: the candidate set and ``move_cost_per_m`` (see :class:`GreedyCandidatePlanner`).
    """

    name = "uncertainty-nerf"

    def __init__(self, field: RadianceFieldConfig | dict[str, Any] | None = None, **kwargs: Any):
        super().__init__(**kwargs)
        # A mapping: RadianceFieldConfig's keywords, as `nbv eval --policy-option 'field={...}'` gives them.
        self.field_config = RadianceFieldConfig(**field) if isinstance(field, dict) else field or RadianceFieldConfig()
        self.field: RadianceField | None = None

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.field = RadianceField(field_bounds(env), self.field_config, self.generator)
        self.views_fitted = 0

    def observe(self, env: PolicyEnv) -> float:
        """Add the env's latest views to the fields and fit them further; return the fit's last loss."""
        frame = env.last_frame
        channels = self.field_config.channels
        if channels == 1:
            images = frame["gray"][..., None]  # (N, A, G, G, 1)
        elif "rgb" in frame:
            images = frame["rgb"]
        else:
            raise ValueError(f"a {channels}-channel radiance field needs colour views; the renderer gives grayscale")
        n, a, side = images.shape[0], images.shape[1], images.shape[2]
        origins, directions = view_rays(frame["poses"], side, frame["fov_deg"])
        self.field.add_views(origins, directions, images.reshape(n, a * side * side, -1).astype(np.float32) / 255.0)
        cfg = self.field_config
        loss = self.field.fit(cfg.first_iterations if self.views_fitted == 0 else cfg.iterations_per_view)
        self.views_fitted += 1
        return loss

    def uncertainty(self, env: PolicyEnv) -> np.ndarray:
        """(N, C) mean ray termination entropy (nats) of every candidate view of every env."""
        side = self.field_config.uncertainty_side
        origins, directions = view_rays(self.candidates, side, env.config.camera.fov_deg)
        entropy = self.field.render(origins, directions)["entropy"].numpy()
        return entropy.reshape(env.num_envs, self.num_candidates, side * side).mean(axis=-1).astype(np.float64)

    def gains(self, env: PolicyEnv) -> np.ndarray:
        self.observe(env)
        return self.uncertainty(env)


class ActiveRMapPlanner(UncertaintyGuidedPlanner):
    """ActiveRMap, "discrete (free)": the uncertainty-guided planner with ActiveRMap's travel term.

    The score of a candidate is its mean ray entropy minus ``travel_weight_per_m`` times the length of the
    move to it (GreedyCandidatePlanner's move cost); ActiveRMap's collision penalty is left out, as the
    supplement does, since the candidates are collision-free.

    Args:
        travel_weight_per_m: nats per metre (:data:`ACTIVERMAP_TRAVEL_WEIGHT_PER_M`).
        **kwargs: ``field`` and the candidate set (see :class:`UncertaintyGuidedPlanner`).
    """

    name = "activermap"

    def __init__(
        self,
        travel_weight_per_m: float = ACTIVERMAP_TRAVEL_WEIGHT_PER_M,
        field: RadianceFieldConfig | dict[str, Any] | None = None,
        **kwargs: Any,
    ):
        super().__init__(move_cost_per_m=travel_weight_per_m, field=field, **kwargs)

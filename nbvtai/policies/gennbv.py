"""GenNBV's multi-source state embedding as a Stable-Baselines3 features extractor.

Supplement (network): the geometric source f^G (the occupancy grid: two Conv3d layers with stride 2,
BatchNorm and ReLU, flattened, Linear -> 256), the semantic source f^S (the last M grayscale views:
two Conv2d layers, flattened, Linear -> 256) and the action history (sin/cos encoded poses,
Linear -> 256) are concatenated and mixed by Linear -> 256. Any source can be switched off, so the
paper's ablation (grid / pose / grayscale, alone and in pairs) can be rerun.

The pose history is encoded by :func:`encode_poses` (``PolicyConfig.pose_encoding``).
"""

from __future__ import annotations

import math
import typing
from typing import Any

import gymnasium
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from nbvtai.config import PolicyConfig
from nbvtai.policies.precision import check_precision, extractor_autocast
from nbvtai.policies.registry import network_extractor

POSE_ENCODINGS: tuple[str, ...] = typing.get_args(typing.get_type_hints(PolicyConfig)["pose_encoding"])
"""The codes of the pose history, the choices of ``PolicyConfig.pose_encoding`` (see :func:`encode_poses`)."""


def pose_code_size(steps: int, dims: int, encoding: str) -> int:
    """Length of :func:`encode_poses`' code of a history of ``steps`` slots of ``dims`` values."""
    if encoding == "sincos":
        return steps * dims * 2 + 1
    return steps * dims * 4 + steps + 1


def encode_poses(poses: torch.Tensor, step: torch.Tensor, mask: torch.Tensor | None, encoding: str) -> torch.Tensor:
    """The code (B, :func:`pose_code_size`) of a pose history: ``poses`` (B, T, 5) normalised to [-1, 1],
    ``step`` (B, 1) views taken / max_steps, ``mask`` (B, T) 1 for the slots holding a pose of the episode.

    'distinct': for each value v, sin(pi v / 2) and cos(pi v / 2) (an angle in [-pi/2, pi/2], which no two
    values share, so x = -8 m and x = +8 m, or pitch -90 and +90 degrees, get different codes), then
    sin(pi v) and cos(pi v) (the periodic code, under which yaw's two ends, one direction, agree); each times
    the slot's mask, so an empty slot codes as zeros whatever it stores; then the mask itself and the step.
    'sincos': sin(pi v) and cos(pi v) of every value and the step, without a mask (what the first trained
    policies saw: -1 and +1 share a code, and an empty slot reads as a pose at the box centre).
    """
    values = poses.float()
    step = step.float().reshape(values.shape[0], -1)[:, :1]
    if encoding == "sincos":
        angles = values.flatten(1) * math.pi
        return torch.cat([torch.sin(angles), torch.cos(angles), step], dim=1)
    if encoding != "distinct":
        raise ValueError(f"pose encoding must be one of {', '.join(POSE_ENCODINGS)}, got {encoding!r}")
    if mask is None:
        raise ValueError("the 'distinct' pose encoding needs the observation's pose_mask")
    mask = mask.float().reshape(values.shape[:2])
    half, full = values * (math.pi / 2.0), values * math.pi
    code = torch.stack([torch.sin(half), torch.cos(half), torch.sin(full), torch.cos(full)], dim=-1)
    code = code * mask[:, :, None, None]
    return torch.cat([code.flatten(1), mask, step], dim=1)


GRID_COORDINATE_SCALE = 0.1
"""Voxel-centre coordinates (metres, about +-12) are scaled to about +-1 before the convolutions."""


class GenNBVExtractor(BaseFeaturesExtractor):
    """Features of an NBV observation dict (``grid``, ``gray``, ``poses``, ``pose_mask``, ``step``).

    Args:
        observation_space: the env's Dict space (one drone).
        use_grid: include f^G, the occupancy-grid branch.
        use_gray: include f^S, the grayscale-views branch.
        use_poses: include the action-history branch.
        embed_dim: width of every branch and of the mixed state (256 in the paper).
        pose_encoding: the code of the pose history, 'distinct' or 'sincos' (see :func:`encode_poses`).
        grid_channels: channels of the two Conv3d layers.
        gray_channels: channels of the two Conv2d layers.
        precision: 'float32' or 'bfloat16', the arithmetic of the branches (``nbvtai.policies.precision``).
    """

    def __init__(
        self,
        observation_space: gymnasium.spaces.Dict,
        use_grid: bool = True,
        use_gray: bool = True,
        use_poses: bool = True,
        embed_dim: int = 256,
        pose_encoding: str = "distinct",
        grid_channels: tuple[int, int] = (16, 32),
        gray_channels: tuple[int, int] = (16, 32),
        precision: str = "float32",
    ):
        if not (use_grid or use_gray or use_poses):
            raise ValueError("GenNBVExtractor: switch on at least one of use_grid, use_gray, use_poses")
        super().__init__(observation_space, features_dim=embed_dim)
        if pose_encoding not in POSE_ENCODINGS:
            raise ValueError(f"pose_encoding must be one of {', '.join(POSE_ENCODINGS)}, got {pose_encoding!r}")
        self.use_grid, self.use_gray, self.use_poses = use_grid, use_gray, use_poses
        self.pose_encoding = pose_encoding
        self.precision = check_precision(precision)
        spaces = observation_space.spaces
        branches = 0
        if use_grid:
            x, y, z, c = spaces["grid"].shape
            self.grid_net = nn.Sequential(
                nn.Conv3d(c, grid_channels[0], kernel_size=3, stride=2, padding=1),
                nn.BatchNorm3d(grid_channels[0]),
                nn.ReLU(),
                nn.Conv3d(grid_channels[0], grid_channels[1], kernel_size=3, stride=2, padding=1),
                nn.BatchNorm3d(grid_channels[1]),
                nn.ReLU(),
                nn.Flatten(),
            )
            with torch.no_grad():
                flat = self.grid_net(torch.zeros(2, c, x, y, z)).shape[1]
            self.grid_head = nn.Sequential(nn.Linear(flat, embed_dim), nn.ReLU())
            # Per-channel scale of the observation: the voxel-centre coordinates, then the state unchanged.
            # A buffer, not a parameter, and not saved: policy files hold the same tensors as before.
            # It is tiled over the voxels: a product whose inner dimension is 4 channels long runs about
            # 2.5 x slower on a CPU than the same products along one flat row per observation.
            scale = torch.ones(c)
            scale[:3] = GRID_COORDINATE_SCALE
            self.register_buffer("grid_scale", scale.repeat(x * y * z), persistent=False)
            branches += 1
        if use_gray:
            m, h, w = spaces["gray"].shape
            self.gray_net = nn.Sequential(
                nn.Conv2d(m, gray_channels[0], kernel_size=5, stride=2, padding=2),
                nn.ReLU(),
                nn.Conv2d(gray_channels[0], gray_channels[1], kernel_size=3, stride=2, padding=1),
                nn.ReLU(),
                nn.Flatten(),
            )
            with torch.no_grad():
                flat = self.gray_net(torch.zeros(1, m, h, w)).shape[1]
            self.gray_head = nn.Sequential(nn.Linear(flat, embed_dim), nn.ReLU())
            branches += 1
        if use_poses:
            steps, dims = spaces["poses"].shape
            if pose_encoding == "distinct" and "pose_mask" not in spaces:
                raise ValueError("the 'distinct' pose encoding needs a pose_mask entry in the observation space")
            self.pose_head = nn.Sequential(nn.Linear(pose_code_size(steps, dims, pose_encoding), embed_dim), nn.ReLU())
            branches += 1
        self.mix = nn.Sequential(nn.Linear(branches * embed_dim, embed_dim), nn.ReLU())

    batch_norm_frozen = False
    """Whether the grid branch's BatchNorm keeps its running statistics in training mode too (see
    :meth:`freeze_batch_norm`)."""

    def freeze_batch_norm(self) -> None:
        """Keep the BatchNorm layers on their running statistics from now on, in training mode too.

        PPO collects its rollouts with the network in evaluation mode (running statistics) and optimises
        it in training mode (each minibatch's own statistics), so the policy it optimises is not the one
        that acted. For a network fitted to a teacher before PPO that gap undid the fit: with batch
        statistics the clone's val AUC fell from 80.8 % to 49.2 % in 26,624 steps (mean approximate KL of
        the first update 1.06), frozen it rose to 83.3 % in 53,248 (first update 0.51;
        ``results/training/``). Frozen, the layers' scale and shift still learn.
        """
        self.batch_norm_frozen = True
        self.train(self.training)

    def train(self, mode: bool = True) -> GenNBVExtractor:
        super().train(mode)
        if self.batch_norm_frozen:
            for module in self.modules():
                if isinstance(module, nn.modules.batchnorm._BatchNorm):
                    module.eval()
        return self

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        with extractor_autocast(self.precision, next(iter(observations.values())).device):
            return self._embed(observations).float()

    def _embed(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = []
        if self.use_grid:
            # One multiply scales the coordinates and keeps the state (x 1.0 is exact), with no slice or
            # concatenation copies. The (N, X, Y, Z, C) observation permuted to (N, C, X, Y, Z) is already
            # channels-last in memory, the layout oneDNN's 3D convolutions are fastest in.
            grid = observations["grid"].float()
            grid = (grid.reshape(grid.shape[0], -1) * self.grid_scale).view(grid.shape).permute(0, 4, 1, 2, 3)
            parts.append(self.grid_head(self.grid_net(grid)))
        if self.use_gray:
            # SB3 already scales uint8 image spaces to [0, 1] (normalize_images=True). Channels-last input
            # gives the same values and a faster oneDNN path for the 2D convolutions, above all backwards.
            gray = observations["gray"].float().contiguous(memory_format=torch.channels_last)
            parts.append(self.gray_head(self.gray_net(gray)))
        if self.use_poses:
            code = encode_poses(
                observations["poses"], observations["step"], observations.get("pose_mask"), self.pose_encoding
            )
            parts.append(self.pose_head(code))
        return self.mix(torch.cat(parts, dim=1))


def gennbv_extractor(settings: PolicyConfig) -> tuple[type[GenNBVExtractor], dict[str, Any]]:
    """The GenNBV extractor and its keywords for a run config's ``policy`` section (``network: gennbv``)."""
    return GenNBVExtractor, {
        "use_grid": settings.use_grid,
        "use_gray": settings.use_gray,
        "use_poses": settings.use_poses,
        "embed_dim": settings.embed_dim,
        "grid_channels": tuple(settings.grid_channels),
        "gray_channels": tuple(settings.gray_channels),
        "pose_encoding": settings.pose_encoding,
        "precision": settings.extractor_precision,
    }


def network_kwargs(network: PolicyConfig, log_std_init: float = 0.0) -> dict:
    """``policy_kwargs`` for SB3's ``PPO("MultiInputPolicy", ...)`` of a run config's ``policy`` section: the
    features extractor its ``network`` names in :mod:`nbvtai.policies.registry` (GenNBV's, or Scan-RL's
    encoder) and the heads.

    ``head_layers`` is the paper's 3-layer MLP for the policy and the value heads (separate networks);
    ``log_std_init`` the Gaussian policy's initial log standard deviation (ignored for discrete actions).
    """
    extractor, extractor_kwargs = network_extractor(network)
    return {
        "features_extractor_class": extractor,
        "features_extractor_kwargs": extractor_kwargs,
        "net_arch": {"pi": list(network.head_layers), "vf": list(network.head_layers)},
        "log_std_init": log_std_init,
    }


def policy_kwargs(
    use_grid: bool = True,
    use_gray: bool = True,
    use_poses: bool = True,
    embed_dim: int = 256,
    head_layers: tuple[int, ...] = (256, 256, 256),
    log_std_init: float = 0.0,
    pose_encoding: str = "distinct",
    precision: str = "float32",
) -> dict:
    """:func:`network_kwargs` of the GenNBV network with these settings (see :class:`PolicyConfig`)."""
    settings = PolicyConfig(
        network="gennbv", use_grid=use_grid, use_gray=use_gray, use_poses=use_poses, embed_dim=embed_dim,
        head_layers=tuple(head_layers), pose_encoding=pose_encoding, extractor_precision=precision,
    )  # fmt: skip
    return network_kwargs(settings, log_std_init=log_std_init)

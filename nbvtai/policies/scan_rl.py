"""Scan-RL's state representation as a Stable-Baselines3 features extractor: the history of RGB views only.

Scan-RL (Peralta et al., "Next-Best View Policy for 3D Reconstruction", ECCV 2020 workshops) picks the next
view on a hemisphere from the last few camera frames stacked along the channels (6 in GenNBV's supplement
study); its released DDQN network encodes them with three blocks of a same-padded convolution (32 filters of
8 x 8, 64 of 4 x 4, 64 of 3 x 3), ReLU and 2 x 2 max pooling, then one dense layer of 256 units. Here that
encoder reads the env's ``rgb`` observation (``env.episode.rgb_history`` views, 3 channels each) and nothing
else: no occupancy grid, no grayscale views, no pose history. It serves two policies of the paper's Table 1:

- Scan-RL itself: this encoder with the hemisphere action (``env.action.kind: hemisphere``, the 3-D
  "hemisphere space"), ``configs/train_scan_rl_cpu.yaml``;
- "Ours with Scan-RL's representation": GenNBV's free 5-D action and training with this encoder in place
  of the multi-source embedding (``configs/experiments/scan_rl_representation.yaml``).

Both are trained with the project's PPO (Scan-RL itself used DDQN on a discrete hemisphere grid, and DDPG
for its continuous variant); one learner for every policy keeps the comparison about the representation
and the action space.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from nbvtai.config import PolicyConfig
from nbvtai.policies.precision import check_precision, extractor_autocast

SCAN_RL_BLOCKS: tuple[tuple[int, int], ...] = ((32, 8), (64, 4), (64, 3))
"""(filters, kernel side) of Scan-RL's three convolution blocks, each followed by ReLU and 2 x 2 max pooling."""


class ScanRLExtractor(BaseFeaturesExtractor):
    """Features of the ``rgb`` entry of an NBV observation dict (C = 3 x views, H, W uint8); other entries
    are not read.

    Args:
        observation_space: the env's Dict space (one drone); it must hold ``rgb``.
        embed_dim: units of the dense layer after the convolutions (256 in Scan-RL).
        precision: 'float32' or 'bfloat16', the arithmetic of the encoder (``nbvtai.policies.precision``).
    """

    def __init__(self, observation_space: gymnasium.spaces.Dict, embed_dim: int = 256, precision: str = "float32"):
        super().__init__(observation_space, features_dim=embed_dim)
        self.precision = check_precision(precision)
        if "rgb" not in observation_space.spaces:
            raise ValueError(
                "the scan-rl network reads the RGB history: set env.episode.rgb_history (and camera.rgb: true)"
            )
        channels, height, width = observation_space["rgb"].shape
        layers: list[nn.Module] = []
        for filters, kernel in SCAN_RL_BLOCKS:
            # Keras' 'same' padding: of the kernel - 1 pixels, the extra one of an even kernel on the right and
            # below (torch's own padding='same' places it alike but copies the input to do so).
            before, after = (kernel - 1) // 2, kernel // 2
            layers += [nn.ZeroPad2d((before, after, before, after)), nn.Conv2d(channels, filters, kernel)]
            layers += [nn.ReLU(), nn.MaxPool2d(2)]
            channels = filters
        self.rgb_net = nn.Sequential(*layers, nn.Flatten())
        if min(height, width) < 2 ** len(SCAN_RL_BLOCKS):
            raise ValueError(f"the scan-rl network needs RGB views of at least 8 x 8 pixels, got {height} x {width}")
        with torch.no_grad():
            flat = self.rgb_net(torch.zeros(1, *observation_space["rgb"].shape)).shape[1]
        self.rgb_head = nn.Sequential(nn.Linear(flat, embed_dim), nn.ReLU())

    def freeze_batch_norm(self) -> None:
        """Nothing to freeze: Scan-RL's encoder has no BatchNorm (training calls this on every extractor)."""

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        # SB3 has already scaled the uint8 image space to [0, 1] (normalize_images=True). Channels-last input
        # takes oneDNN's faster path for the full-resolution first convolution: 1.6 to 1.9 x for a minibatch's
        # forward and backward pass at 32 x 32 x 18 on 2 cores.
        rgb = observations["rgb"].float().contiguous(memory_format=torch.channels_last)
        with extractor_autocast(self.precision, rgb.device):
            return self.rgb_head(self.rgb_net(rgb)).float()


def scan_rl_extractor(settings: PolicyConfig) -> tuple[type[ScanRLExtractor], dict[str, Any]]:
    """Scan-RL's encoder and its keywords for a run config's ``policy`` section (``network: scan-rl``; the
    ``use_*`` and ``pose_encoding`` keys are not read)."""
    return ScanRLExtractor, {"embed_dim": settings.embed_dim, "precision": settings.extractor_precision}

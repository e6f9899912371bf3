import itertools

import numpy as np
import pytest
import torch
from gymnasium import spaces

from nbvtai.policies.gennbv import GenNBVExtractor, policy_kwargs


def _space(grid=(20, 20, 20), gray=(5, 64, 64), steps=100):
    return spaces.Dict(
        {
            "grid": spaces.Box(-np.inf, np.inf, shape=grid + (4,), dtype=np.float32),
            "gray": spaces.Box(0, 255, shape=gray, dtype=np.uint8),
            "poses": spaces.Box(-1.0, 1.0, shape=(steps, 5), dtype=np.float32),
            "step": spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32),
        }
    )


@pytest.mark.parametrize(
    "switches",
    [s for s in itertools.product([True, False], repeat=3) if any(s)],
    ids=lambda s: "".join("GSP"[i] for i, on in enumerate(s) if on),
)
def test_gennbv_extractor_shapes_for_every_ablation(switches):
    use_grid, use_gray, use_poses = switches
    space = _space()
    extractor = GenNBVExtractor(space, use_grid=use_grid, use_gray=use_gray, use_poses=use_poses)
    batch = {
        key: torch.as_tensor(np.stack([sub.sample() for _ in range(3)])).float() for key, sub in space.spaces.items()
    }
    features = extractor(batch)
    assert features.shape == (3, 256)
    assert torch.isfinite(features).all()
    has_branch = [hasattr(extractor, name) for name in ("grid_net", "gray_net", "pose_head")]
    assert has_branch == list(switches)


def test_gennbv_extractor_needs_a_source():
    with pytest.raises(ValueError, match="at least one"):
        GenNBVExtractor(_space(), use_grid=False, use_gray=False, use_poses=False)


def test_gennbv_extractor_other_sizes():
    extractor = GenNBVExtractor(_space(grid=(32, 32, 16), gray=(2, 32, 32), steps=30), embed_dim=64)
    batch = {
        key: torch.as_tensor(np.stack([sub.sample()])).float()
        for key, sub in _space((32, 32, 16), (2, 32, 32), 30).spaces.items()
    }
    assert extractor(batch).shape == (1, 64)


def test_gennbv_policy_kwargs_three_layer_heads():
    kwargs = policy_kwargs(use_gray=False)
    assert kwargs["net_arch"] == {"pi": [256, 256, 256], "vf": [256, 256, 256]}
    assert kwargs["features_extractor_kwargs"]["use_gray"] is False

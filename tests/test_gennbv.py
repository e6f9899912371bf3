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


def test_gennbv_extractor_computes_the_plain_formulation():
    """The layout tricks of forward (one multiply for the coordinate scale, channels-last grayscale views)
    give the features of the plain formulation: scaled coordinates concatenated with the state, NCDHW and
    NCHW tensors in their default layout."""
    from nbvtai.policies.gennbv import GRID_COORDINATE_SCALE

    torch.manual_seed(0)
    space = _space(steps=30)
    extractor = GenNBVExtractor(space).eval()
    rng = np.random.default_rng(1)
    grid = rng.uniform(-12, 12, (4, 20, 20, 20, 4)).astype(np.float32)
    grid[..., 3] = rng.integers(-1, 2, grid.shape[:-1])
    batch = {
        "grid": torch.as_tensor(grid),
        "gray": torch.as_tensor(rng.uniform(0, 1, (4, 5, 64, 64)).astype(np.float32)),
        "poses": torch.as_tensor(rng.uniform(-1, 1, (4, 30, 5)).astype(np.float32)),
        "step": torch.full((4, 1), 0.3),
    }
    with torch.no_grad():
        features = extractor(batch)
        g = batch["grid"]
        plain_grid = torch.cat([g[..., :3] * GRID_COORDINATE_SCALE, g[..., 3:]], dim=-1)
        plain_grid = plain_grid.permute(0, 4, 1, 2, 3).contiguous()
        angles = batch["poses"].flatten(1) * np.pi
        parts = [
            extractor.grid_head(extractor.grid_net(plain_grid)),
            extractor.gray_head(extractor.gray_net(batch["gray"].contiguous())),
            extractor.pose_head(torch.cat([torch.sin(angles), torch.cos(angles), batch["step"]], dim=1)),
        ]
        plain = extractor.mix(torch.cat(parts, dim=1))
    torch.testing.assert_close(features, plain, rtol=1e-5, atol=1e-5)
    # The scale is a constant of the network, not a weight: policy files hold the same tensors as before.
    assert "grid_scale" not in extractor.state_dict()

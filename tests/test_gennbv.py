import itertools

import numpy as np
import pytest
import torch
from gymnasium import spaces

from nbvtai.policies.gennbv import GenNBVExtractor, encode_poses, policy_kwargs, pose_code_size


def _space(grid=(20, 20, 20), gray=(5, 64, 64), steps=100):
    return spaces.Dict(
        {
            "grid": spaces.Box(-np.inf, np.inf, shape=grid + (4,), dtype=np.float32),
            "gray": spaces.Box(0, 255, shape=gray, dtype=np.uint8),
            "poses": spaces.Box(-1.0, 1.0, shape=(steps, 5), dtype=np.float32),
            "pose_mask": spaces.Box(0.0, 1.0, shape=(steps,), dtype=np.float32),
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
    extractor = GenNBVExtractor(space, pose_encoding="sincos").eval()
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


# ------------------------------------------------------------------------------------------- pose code


def _history(poses, filled):
    """A batch of one history of ``len(poses)`` slots, the first ``filled`` of them flown."""
    poses = torch.as_tensor(np.asarray(poses, np.float32))[None]
    mask = (torch.arange(poses.shape[1]) < filled).float()[None]
    return poses, torch.full((1, 1), filled / poses.shape[1]), mask


@pytest.mark.parametrize("coordinate", range(5))
def test_distinct_code_tells_the_two_ends_of_every_coordinate_apart(coordinate):
    # x = -8 m and x = +8 m (or pitch -90 and +90 degrees) are -1 and +1 after normalisation.
    low, high = np.zeros((3, 5)), np.zeros((3, 5))
    low[0, coordinate], high[0, coordinate] = -1.0, 1.0
    code_low = encode_poses(*_history(low, 1), encoding="distinct")
    code_high = encode_poses(*_history(high, 1), encoding="distinct")
    assert code_low.shape == (1, pose_code_size(3, 5, "distinct"))
    # sin(pi v / 2) is -1 against +1: the codes differ by 2 in that entry.
    assert (code_low - code_high).abs().max().item() == pytest.approx(2.0)
    # The code that came before could not tell them apart.
    sincos_low = encode_poses(*_history(low, 1), encoding="sincos")
    sincos_high = encode_poses(*_history(high, 1), encoding="sincos")
    torch.testing.assert_close(sincos_low, sincos_high, atol=1e-6, rtol=0)


def test_distinct_code_is_injective_on_random_poses():
    rng = np.random.default_rng(2)
    poses = rng.uniform(-1, 1, (200, 5))
    codes = [encode_poses(*_history(p[None], 1), encoding="distinct") for p in poses]
    codes = torch.cat(codes).numpy()
    # Each value is recovered from its (sin, cos) pair of pi v / 2: the code is a one-to-one map.
    recovered = np.arctan2(codes[:, 0:20:4], codes[:, 1:20:4]) * 2.0 / np.pi
    np.testing.assert_allclose(recovered, poses, atol=1e-5)


def test_empty_slots_code_as_zeros_apart_from_their_mask():
    rng = np.random.default_rng(3)
    poses = rng.uniform(-1, 1, (4, 5))
    code = encode_poses(*_history(poses, 2), encoding="distinct")[0].numpy()
    per_value, mask, step = code[: 4 * 5 * 4].reshape(4, 5, 4), code[80:84], code[84:]
    np.testing.assert_array_equal(per_value[2:], 0.0)
    np.testing.assert_array_equal(mask, [1, 1, 0, 0])
    assert step == pytest.approx([0.5])
    # sin^2 + cos^2 = 1 for both angles of every value of a flown slot.
    np.testing.assert_allclose((per_value[:2] ** 2).reshape(2, 5, 2, 2).sum(-1), 1.0, rtol=1e-6)


def test_masked_code_does_not_depend_on_what_an_empty_slot_holds():
    rng = np.random.default_rng(4)
    poses = rng.uniform(-1, 1, (6, 5))
    other = poses.copy()
    other[3:] = rng.uniform(-1, 1, (3, 5))  # slots 3..5 are empty: anything may be stored there
    first = encode_poses(*_history(poses, 3), encoding="distinct")
    second = encode_poses(*_history(other, 3), encoding="distinct")
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    # An empty slot and a slot flown at the box centre (stored as zeros alike) no longer look the same.
    centre = np.zeros((6, 5))
    empty = encode_poses(*_history(centre, 3), encoding="distinct")[:, :-1]  # the step differs anyway
    flown = encode_poses(*_history(centre, 4), encoding="distinct")[:, :-1]
    assert not torch.equal(empty, flown)


def test_distinct_code_needs_the_pose_mask():
    space = _space()
    del space.spaces["pose_mask"]
    with pytest.raises(ValueError, match="pose_mask"):
        GenNBVExtractor(space)
    GenNBVExtractor(space, pose_encoding="sincos")  # the code of the first trained policies needs none
    with pytest.raises(ValueError, match="pose_encoding"):
        GenNBVExtractor(_space(), pose_encoding="fourier")


def test_frozen_batch_norm_gives_the_same_features_in_training_mode():
    """PPO optimises in training mode what it collected in evaluation mode: frozen, the two agree."""
    space = _space(grid=(8, 8, 8), gray=(2, 16, 16), steps=6)
    extractor = GenNBVExtractor(space, embed_dim=16)
    generator = torch.Generator().manual_seed(0)
    batch = {key: torch.rand((4,) + sub.shape, generator=generator) * 2 - 1 for key, sub in space.spaces.items()}
    extractor.train()
    extractor(batch)  # running statistics move away from their initial values
    extractor.eval()
    reference = extractor(batch)
    extractor.train()
    assert not torch.allclose(extractor(batch), reference)  # batch statistics differ from the running ones
    extractor.freeze_batch_norm()
    extractor.eval()
    reference = extractor(batch)
    extractor.train()
    running = [m.running_mean.clone() for m in extractor.modules() if isinstance(m, torch.nn.BatchNorm3d)]
    torch.testing.assert_close(extractor(batch), reference)
    after = [m.running_mean for m in extractor.modules() if isinstance(m, torch.nn.BatchNorm3d)]
    assert all(torch.equal(a, b) for a, b in zip(running, after))  # and they no longer move


def _copy_weights(source: torch.nn.Module, target: torch.nn.Module) -> None:
    target.load_state_dict(source.state_dict())


def test_bfloat16_extractor_matches_float32_within_bfloat16_rounding_and_keeps_float32_weights():
    space = _space(steps=30)
    torch.manual_seed(0)
    exact = GenNBVExtractor(space)
    fast = GenNBVExtractor(space, precision="bfloat16")
    _copy_weights(exact, fast)
    batch = {
        key: torch.as_tensor(np.stack([sub.sample() for _ in range(8)])).float() for key, sub in space.spaces.items()
    }
    batch["gray"] /= 255.0  # as SB3 scales image spaces
    reference, features = exact(batch), fast(batch)
    assert features.dtype == torch.float32
    # bfloat16 keeps 8 significant bits: each product is within 2^-8 relative, and the errors of a few
    # layers' sums stay within a few percent of the features' scale.
    scale = reference.abs().max()
    assert torch.allclose(features, reference, atol=0.05 * float(scale), rtol=0.0)
    assert not torch.equal(features, reference)  # the bfloat16 path did run
    features.sum().backward()
    grads = [p.grad for p in fast.parameters() if p.requires_grad]
    assert all(g is not None and g.dtype == torch.float32 and torch.isfinite(g).all() for g in grads)
    assert all(p.dtype == torch.float32 for p in fast.parameters())


def test_extractor_precision_reaches_both_networks_and_unknown_ones_are_refused():
    from nbvtai.config import PolicyConfig
    from nbvtai.policies.gennbv import network_kwargs

    for network in ("gennbv", "scan-rl"):
        kwargs = network_kwargs(PolicyConfig(network=network, extractor_precision="bfloat16"))
        assert kwargs["features_extractor_kwargs"]["precision"] == "bfloat16"
    with pytest.raises(ValueError, match="extractor precision must be one of float32, bfloat16"):
        GenNBVExtractor(_space(), precision="float16")


def test_bfloat16_warns_where_the_device_only_emulates_it_and_float32_never_does(monkeypatch):
    import warnings

    from nbvtai.policies import precision

    cpu = torch.device("cpu")
    monkeypatch.setattr(precision, "native_bfloat16", lambda device_type: False)
    with pytest.warns(UserWarning, match="no native bfloat16 arithmetic.*extractor_precision: float32"):
        precision.extractor_autocast("bfloat16", cpu)
    monkeypatch.setattr(precision, "native_bfloat16", lambda device_type: True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        precision.extractor_autocast("bfloat16", cpu)
        precision.extractor_autocast("float32", cpu)
    # The real test agrees with torch's own list of the CPU's capabilities.
    monkeypatch.undo()
    if torch.backends.cpu.get_cpu_capability() in ("DEFAULT", "AVX2"):
        assert not precision.native_bfloat16("cpu")

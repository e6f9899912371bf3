"""The radiance-field planners: the field's depth on a toy box, its uncertainty, ActiveRMap's travel term, nbv eval."""

import dataclasses

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cli.main import app
from nbvtai.geometry.camera import look_at_pose
from nbvtai.policies.radiance import ActiveRMapPlanner, UncertaintyGuidedPlanner, view_rays
from nbvtai.policies.radiance_field import RadianceField, RadianceFieldConfig
from nbvtai.policies.registry import make_planner, policy_entry, policy_names
from nbvtai.reporting.reports import read_report

RADIANCE_PLANNERS = [
    name for name in policy_names("planner") if policy_entry(name).target.startswith("nbvtai.policies.radiance:")
]
"""The radiance-field planners of the registry."""

BOX = np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 3.0]])
"""The toy building, metres: a 4 x 4 x 3 m box on the ground."""
FIELD_BOX = np.array([[[-2.5, -2.5, 0.0], [2.5, 2.5, 3.5]]])
"""The field's box around it (0.5 m margin, as the planners'); 48 cells give 0.104 x 0.104 x 0.073 m cells."""
FACE_GRAY = {(0, 0): 0.4, (0, 1): 0.6, (1, 0): 0.5, (1, 1): 0.7, (2, 0): 0.2, (2, 1): 0.9}
"""Gray of each face by (axis, ray direction negative along it): a shaded, texture-less box as the renderer's."""
GROUND_GRAY, SKY_GRAY = 0.5, 0.0
TOY_BOX_FIELD = RadianceFieldConfig(kind="grid", initial_density_per_m=1.0)
"""The field of the toy-box tests: its depth is most accurate at 1/m (RadianceFieldConfig's
initial_density_per_m); the planners' 100/m was chosen on val houses for the views it picks. The tests
that hold for both kinds of field replace ``kind``."""


def trace_box(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic ray casting (slab test) of the box and the ground: distance along unit rays, gray, box hit."""
    directions = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    inverse = 1.0 / np.where(np.abs(directions) < 1e-12, 1e-12, directions)
    t0, t1 = (BOX[0] - origins) * inverse, (BOX[1] - origins) * inverse
    entry = np.minimum(t0, t1)
    near, far, axis = entry.max(-1), np.maximum(t0, t1).min(-1), entry.argmax(-1)
    box = (near < far) & (near > 0)
    negative = (np.take_along_axis(directions, axis[..., None], -1)[..., 0] < 0).astype(int)
    face = np.vectorize(lambda a, s: FACE_GRAY[(int(a), int(s))])(axis, negative)
    down = directions[..., 2] < 0
    ground = np.where(down, -origins[..., 2] / np.where(down, directions[..., 2], -1.0), np.inf)
    depth = np.where(box, near, ground)
    gray = np.where(box, face, np.where(np.isfinite(ground), GROUND_GRAY, SKY_GRAY))
    return depth, gray, box


def box_views(elevation_deg, azimuth_deg, radius_m: float = 8.0, side: int = 64):
    """Rays of side x side views on a sphere around the box, looking at its centre: origins, directions (1, R, 3)."""
    elevation, azimuth = np.radians(elevation_deg), np.radians(azimuth_deg)
    position = radius_m * np.stack(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=-1
    )
    poses = look_at_pose(position, np.tile([0.0, 0.0, 1.5], (len(position), 1)))
    return view_rays(poses[None], side, 90.0)


def fitted_field(elevation_deg, azimuth_deg, iterations: int, config: RadianceFieldConfig = TOY_BOX_FIELD):
    origins, directions = box_views(elevation_deg, azimuth_deg)
    _, gray, _ = trace_box(origins, directions)
    field = RadianceField(FIELD_BOX, config, torch.Generator().manual_seed(0))
    field.add_views(origins, directions, gray[..., None])
    field.fit(iterations)
    return field


def test_a_field_holding_the_true_box_renders_its_depth_within_a_cell():
    field = RadianceField(FIELD_BOX, RadianceFieldConfig(kind="grid"), torch.Generator().manual_seed(0))
    r = field.config.resolution
    axes = [torch.linspace(float(FIELD_BOX[0, 0, k]), float(FIELD_BOX[0, 1, k]), r) for k in range(3)]
    z, y, x = torch.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    inside = (x.abs() <= 2.0) & (y.abs() <= 2.0) & (z <= 3.0)
    with torch.no_grad():
        field.density[:] = torch.where(inside, 6.0, -20.0)  # log density: 400 /m inside, none outside
    origins, directions = box_views([30.0, 60.0], [10.0, 200.0])
    true, _, box = trace_box(origins, directions)
    depth = field.render(origins, directions)["depth"].numpy()
    assert box.sum() > 500
    cell = (FIELD_BOX[0, 1] - FIELD_BOX[0, 0]).max() / (r - 1)
    # Trilinear sampling smears the box's step over one cell (a ray grazing an edge may slip through it);
    # the ground beyond the box is analytic.
    assert np.median(np.abs(depth - true)[box]) < cell
    assert np.median(np.abs(depth - true)[~box & np.isfinite(true)]) < 1e-3


@pytest.mark.parametrize("kind", ["grid", "vm"])
def test_the_fitted_field_renders_the_toy_box_depth_of_held_out_views(kind):
    # 8 views around the box at two heights, then 3 views none of them took.
    config = dataclasses.replace(TOY_BOX_FIELD, kind=kind)
    field = fitted_field([50.0, 25.0] * 4, np.arange(8) * 45.0, iterations=300, config=config)
    origins, directions = box_views([35.0, 35.0, 60.0], [22.5, 200.0, 300.0])
    true, gray, box = trace_box(origins, directions)
    out = field.render(origins, directions)
    error = np.abs(out["depth"].numpy() - true)[box]
    # The field holding the true box is off by under a cell (0.104 m, above); 8 views of texture-less faces
    # leave the fit a few cells of slack (0.36 m measured), and its ray entropy prior pulls surfaces a little
    # towards the camera.
    assert error.mean() < 0.45, error.mean()
    assert np.median(error) < 0.3, np.median(error)
    assert np.abs(out["colour"].numpy()[..., 0] - gray).mean() < 0.05


@pytest.mark.parametrize("kind", ["grid", "vm"])
def test_a_candidate_looking_at_an_unseen_side_is_more_uncertain(kind):
    # Views of the +x half only: the -x faces are never seen.
    config = dataclasses.replace(TOY_BOX_FIELD, kind=kind)
    field = fitted_field([50.0, 25.0] * 3, [-50.0, -50.0, 0.0, 0.0, 50.0, 50.0], iterations=150, config=config)
    entropy = {}
    for name, azimuth in (("seen", 20.0), ("unseen", 180.0)):
        origins, directions = box_views([35.0], [azimuth], side=12)
        entropy[name] = float(field.render(origins, directions)["entropy"].mean())
    # Rays that miss the box (ground and sky, about 90 % of both views) weigh in alike and dilute the gap.
    assert entropy["unseen"] > 1.2 * entropy["seen"], entropy


class HandBuiltUncertainty(ActiveRMapPlanner):
    """ActiveRMap's choice with a hand-built uncertainty instead of the field's (the travel term under test)."""

    def __init__(self, uncertainty: dict[int, float], **kwargs):
        super().__init__(**kwargs)
        self.hand_built = uncertainty

    def gains(self, env):
        gains = np.zeros((env.num_envs, self.num_candidates))
        for candidate, value in self.hand_built.items():
            gains[:, candidate] = value
        return gains


def test_the_travel_term_prefers_a_near_candidate_of_similar_uncertainty(nbv_dataset):
    from nbvtai.envs import BatchedNBVEnv

    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=1, depth_size=32, gray_size=16)
    env.reset(seed=0, scene_ids=[0])
    planner = HandBuiltUncertainty({})
    planner.reset(env)
    start = env.poses[0, 0, :3]
    distance = np.linalg.norm(planner.candidates[0, :, :3] - start, axis=-1)
    # From the fixed first view straight above the building: a high-ring candidate is near, a low one far.
    near, far = int(np.argmin(distance)), int(np.argmax(distance))
    assert distance[far] - distance[near] > 8.0
    uncertainty = {far: 1.0, near: 0.9}  # the far view slightly more uncertain
    for weight, expected in ((0.0, far), (0.02, near)):
        planner = HandBuiltUncertainty(uncertainty, travel_weight_per_m=weight)
        planner.reset(env)
        pose = planner.next_poses(env)[0, 0]
        np.testing.assert_allclose(pose, planner.candidates[0, expected], atol=1e-5)
    # A 0.1-nat lead over 8+ m of travel costs more than 0.02 nats/m allow; a 0.3-nat lead does not.
    planner = HandBuiltUncertainty({far: 1.2, near: 0.9}, travel_weight_per_m=0.02)
    planner.reset(env)
    assert distance[far] - distance[near] < 15.0
    np.testing.assert_allclose(planner.next_poses(env)[0, 0], planner.candidates[0, far], atol=1e-5)


def test_the_radiance_planners_are_made_by_name():
    assert isinstance(make_planner("uncertainty-nerf"), UncertaintyGuidedPlanner)
    assert isinstance(make_planner("activermap"), ActiveRMapPlanner)
    assert {UncertaintyGuidedPlanner.name, ActiveRMapPlanner.name} == set(RADIANCE_PLANNERS)
    assert not any(policy_entry(name).stochastic or policy_entry(name).privileged for name in RADIANCE_PLANNERS)
    assert make_planner("uncertainty-nerf").move_cost_per_m == 0.0 < make_planner("activermap").move_cost_per_m


@pytest.mark.slow
@pytest.mark.parametrize("policy", RADIANCE_PLANNERS)
def test_nbv_eval_runs_the_radiance_planners_reproducibly(nbv_dataset, tmp_path, policy):
    runner = CliRunner()
    reports = []
    for run in range(2 if policy == "uncertainty-nerf" else 1):
        out = tmp_path / f"{policy}_{run}.json"
        arguments = ["eval", "--policy", policy, "--dataset", str(nbv_dataset), "--views", "3", "--scenes", "1"]
        result = runner.invoke(app, [*arguments, "--out", str(out)])
        assert result.exit_code == 0, result.output
        reports.append(read_report(out))
    report = reports[0]
    assert report["policy"] == policy and len(report["episodes"]) == 1
    episode = report["episodes"][0]
    assert episode["num_views"] == 3 and episode["coverage_curve"][-1] > episode["coverage_curve"][0]
    if len(reports) == 2:
        # The same seed gives the same episodes (the wall time differs).
        assert reports[0]["episodes"] == reports[1]["episodes"]


def test_nbv_eval_takes_the_fields_settings_as_a_policy_option(nbv_dataset, small_config, tmp_path):
    """A mapping option (`field={...}`, RadianceFieldConfig's keywords) reaches the field, and its braces do not
    break the progress bar that names the policy and its options."""
    out = tmp_path / "r.json"
    field = "field={resolution: 8, samples_per_ray: 8, rays_per_iteration: 64, first_iterations: 2, " \
            "iterations_per_view: 1, uncertainty_side: 2, initial_density_per_m: 0.1}"  # fmt: skip
    arguments = ["eval", "--policy", "uncertainty-nerf", "--dataset", str(nbv_dataset), "--views", "2", "--scenes", "1",
                 "--config", str(small_config), "--policy-option", field, "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, arguments)
    assert result.exit_code == 0, result.output
    assert read_report(out)["episodes"][0]["num_views"] == 2
    planner = make_planner("uncertainty-nerf", field={"resolution": 8, "initial_density_per_m": 0.1})
    assert planner.field_config == RadianceFieldConfig(resolution=8, initial_density_per_m=0.1)


@pytest.mark.parametrize("kind", ["grid", "vm"])
def test_a_held_out_views_psnr_rises_as_views_are_added(kind):
    """The field predicts a view it never took better from more views: PSNR against the analytic render."""
    config = dataclasses.replace(TOY_BOX_FIELD, kind=kind)
    origins, directions = box_views([40.0, 40.0], [112.5, 292.5], side=32)
    _, gray, _ = trace_box(origins, directions)

    def held_out_psnr(field: RadianceField) -> float:
        colour = field.render(origins, directions)["colour"].numpy()[..., 0]
        return float(-10.0 * np.log10(np.mean((colour - gray) ** 2)))

    psnr = [
        held_out_psnr(fitted_field([45.0] * n, np.arange(n) * 360.0 / n, iterations=40 * n, config=config))
        for n in (1, 2, 8)
    ]
    assert psnr[0] < psnr[1] < psnr[2], psnr
    assert psnr[2] > psnr[0] + 3.0, psnr


def test_the_spherical_harmonics_are_orthonormal_over_the_sphere():
    """Their Gram matrix over a Fibonacci lattice of directions (the sphere's area 4 pi) is the identity."""
    from nbvtai.policies.radiance_field import sh_basis

    count = 20000
    z = 1.0 - (2.0 * np.arange(count) + 1.0) / count
    angle = np.arange(count) * np.pi * (3.0 - np.sqrt(5.0))
    ring = np.sqrt(1.0 - z * z)
    directions = torch.as_tensor(np.stack([ring * np.cos(angle), ring * np.sin(angle), z], -1), dtype=torch.float64)
    basis = sh_basis(directions, 2) * 0.28209479177387814  # undo the scaling that makes the constant term 1
    gram = (basis.T @ basis).numpy() * 4.0 * np.pi / count
    np.testing.assert_allclose(gram, np.eye(9), atol=2e-3)
    assert torch.equal(sh_basis(directions[:5], 0), torch.ones(5, 1, dtype=torch.float64))

"""What every policy is: the :class:`Policy` protocol, the :class:`Planner` base class, the env as a policy
sees it (:class:`PolicyEnv`) and the ground truth that only privileged planners are given (:class:`GroundTruth`).

A policy acts on an env: ``reset(env, seed, ground_truth)`` at the start of the episodes of all envs, then
``act(env, observations)`` returns the (N, A, D) actions of the next step. The env it is given is a
:class:`PolicyEnv`: the drones' poses, the occupancy grids, the latest views, the action map and the
collision rule, and nothing of the coverage tracker's ground truth. A privileged planner (an oracle, a
reference for what a policy could reach, never a rival) is given a :class:`GroundTruth` as well;
:func:`policy_inputs` builds both for a policy, the ground truth only where the policy is privileged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from nbvtai.geometry.spherical import HEMISPHERE_MIN_RADIUS_M

if TYPE_CHECKING:
    from gymnasium import spaces

    from nbvtai.config import EnvConfig
    from nbvtai.envs.actions import PoseSpace
    from nbvtai.envs.core import BatchedNBVEnv
    from nbvtai.sim.occupancy import OccupancyGrid
    from nbvtai.sim.scene_bank import SceneBank


@runtime_checkable
class Policy(Protocol):
    """A next-best-view policy: a planner or a trained network (``nbvtai.policies.registry`` lists them)."""

    name: str
    """The policy's name in reports."""
    stochastic: bool
    """Whether its views are drawn at random, so that an evaluation averages over several seeds."""
    privileged: bool
    """Whether it reads the ground truth (:class:`GroundTruth`): a reference, not a rival."""

    def reset(self, env: Any, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        """Start of new episodes in all envs (after ``env.reset``)."""

    def act(self, env: Any, observations: dict[str, Any] | None = None) -> np.ndarray:
        """(N, A, D) actions of the env's action space for the next step."""

    def describe(self, env: Any) -> dict[str, Any]:
        """Per-env facts a report should state (e.g. the hemisphere radius per scene)."""


class GroundTruth:
    """The ground truth a privileged planner reads: the scenes' meshes and the coverage tracker's GT voxels.

    Built from a :class:`nbvtai.envs.BatchedNBVEnv` and handed only to privileged planners (at ``reset``);
    every other policy acts on a :class:`PolicyEnv`, through which none of this can be reached.

    Args:
        env: the env whose episodes the planner flies.
    """

    def __init__(self, env: BatchedNBVEnv):
        self._env = env
        self._coverage = env.coverage
        self.scene_bank: SceneBank = env.scene_bank
        """The scenes' meshes on the device, to render candidate views against, each in its own frame: render
        the poses :meth:`scene_poses` gives."""

    def scene_poses(self, poses: np.ndarray) -> np.ndarray:
        """World poses (N, C, 5) in each env's scene frame, where :attr:`scene_bank` holds the meshes (the
        episode's placement of the building, ``BatchedNBVEnv.scene_poses``)."""
        return self._env.scene_poses(poses)

    def candidate_gain(self, frame: dict[str, Any], poses: np.ndarray) -> np.ndarray:
        """(N, C) GT voxels each candidate view would newly observe
        (:meth:`nbvtai.sim.coverage.CoverageTracker.candidate_gain`); ``poses`` (N, C, 5) are the world poses
        whose :meth:`scene_poses` rendered ``frame``."""
        return self._coverage.candidate_gain(frame, self.scene_poses(poses))

    def candidate_voxels(self, frame: dict[str, Any], poses: np.ndarray) -> np.ndarray:
        """(N, C, W) uint32 bitsets of the GT voxels each candidate view would newly observe
        (:meth:`nbvtai.sim.coverage.CoverageTracker.candidate_voxels`); ``poses`` as in :meth:`candidate_gain`."""
        return self._coverage.candidate_voxels(frame, self.scene_poses(poses))

    def observed_voxels(self) -> np.ndarray:
        """(N,) GT voxels of each env observed so far."""
        return self._coverage.observed_voxels()


class _EnvAttribute:
    """A read-only attribute of :class:`PolicyEnv` that reads the env's attribute of the same name, live."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, view: PolicyEnv | None, owner: type | None = None) -> Any:
        if view is None:
            return self
        return getattr(view._PolicyEnv__env, self.name)


class PolicyEnv:
    """The env as a policy sees it: a live view of a :class:`nbvtai.envs.BatchedNBVEnv` with what a drone
    and its own map know, and nothing of the ground truth.

    It gives the poses, the occupancy grids built from the views, the latest views themselves, the action
    map, the collision rule of a move and the buildings' bounding boxes, where each episode placed them (the
    hemisphere's radius and a radiance field's box are drawn from them). The coverage tracker, the GT points
    and the meshes are not in it, and none of its attributes or methods leads to them; a privileged planner is
    given them as a :class:`GroundTruth`.

    Args:
        env: the env the policy acts in.
    """

    __slots__ = ("__env",)

    def __init__(self, env: BatchedNBVEnv):
        self.__env = env

    def __getattr__(self, name: str) -> Any:
        # Reached only for a name the view does not define: say why it is missing.
        raise AttributeError(
            f"a policy's view of the env has no {name!r}; what the ground truth gives is handed to privileged "
            "planners only, at reset (ground_truth=)"
        )

    num_envs: int = _EnvAttribute()
    """N, envs stepped together."""
    num_drones: int = _EnvAttribute()
    """A, drones per env."""
    possible_agents: list[str] = _EnvAttribute()
    """The drones' agent names."""
    config: EnvConfig = _EnvAttribute()
    """The env's settings (camera, grid, action map...)."""
    max_steps: int = _EnvAttribute()
    """Views per episode."""
    poses: np.ndarray = _EnvAttribute()
    """(N, A, 5) the drones' current poses, radians."""
    scene_ids: np.ndarray = _EnvAttribute()
    """(N,) the scene of each env (index into the env's scenes)."""
    step_count: np.ndarray = _EnvAttribute()
    """(N,) views taken in each env's episode."""
    pose_space: PoseSpace = _EnvAttribute()
    """The action map and its pose bounds."""
    occupancy: OccupancyGrid = _EnvAttribute()
    """The envs' occupancy grids, built from the views taken so far."""
    last_frame: dict[str, Any] | None = _EnvAttribute()
    """The renderer's output of the latest views (depth, hit kind, gray...)."""
    scene_bounds: np.ndarray = _EnvAttribute()
    """(K, 2, 3) bounding box of every scene's building in its own frame, metres (its size)."""
    building_bounds: np.ndarray = _EnvAttribute()
    """(N, 2, 3) world bounding box of each env's building as the episode placed it, metres."""

    def observation_space(self, agent: str | None = None) -> spaces.Dict:
        """The observation space of one drone (unbatched)."""
        return self.__env.observation_space(agent)

    def observations(self) -> dict[str, dict[str, np.ndarray]]:
        """Current observations keyed by agent."""
        return self.__env.observations()

    def move_collides(self, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, A) whether each move collides and (N, A) its length in metres (``BatchedNBVEnv.move_collides``)."""
        return self.__env.move_collides(start, end)

    def to_action(self, poses: np.ndarray) -> np.ndarray:
        """The (N, A, D) actions that move the drones to ``poses`` (N, A, 5) radians."""
        return self.__env.to_action(poses)

    def hemisphere_radius(self, scene: int, minimum_m: float = HEMISPHERE_MIN_RADIUS_M) -> float:
        """The hemisphere baselines' radius for scene ``scene``, metres (``BatchedNBVEnv.hemisphere_radius``)."""
        return self.__env.hemisphere_radius(scene, minimum_m)

    def orbit_centres(self) -> np.ndarray | None:
        """(N, 1, 3) footprint centres the hemisphere is drawn about, or None: none moved
        (``BatchedNBVEnv.orbit_centres``)."""
        return self.__env.orbit_centres()


def policy_inputs(policy: Policy, env: BatchedNBVEnv) -> tuple[PolicyEnv, GroundTruth | None]:
    """The env view ``policy`` acts on and, only where it is privileged, the ground truth it is reset with."""
    return PolicyEnv(env), GroundTruth(env) if policy.privileged else None


class Planner:
    """Base class: a planner chooses the next pose of every drone of every env.

    Planners think in poses (radians) and convert them with ``env.to_action``. A subclass that reads the
    ground truth sets ``privileged = True`` and reads ``self.ground_truth`` after :meth:`reset`.
    """

    name = "planner"
    stochastic = False
    """Whether its poses are drawn at random (the evaluation's default seeds follow it)."""
    privileged = False
    """Whether it reads the ground truth: it must be reset with one, and no other planner is given it."""

    def reset(self, env: PolicyEnv | BatchedNBVEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        """Start of new episodes in all envs (after ``env.reset``).

        Args:
            env: the env's view (:func:`policy_inputs`).
            seed: seed of the planner's own random draws.
            ground_truth: the env's ground truth; given to a privileged planner, and to no other.
        """
        if self.privileged and ground_truth is None:
            raise ValueError(
                f"policy {self.name!r} is privileged: it reads the ground truth, and was reset without it "
                "(reset(env, seed, ground_truth=GroundTruth(env)); nbvtai.policies.base.policy_inputs builds it)"
            )
        if not self.privileged and ground_truth is not None:
            raise ValueError(f"policy {self.name!r} is not privileged: it must not be given the ground truth")
        self.ground_truth = ground_truth
        self.rng = np.random.default_rng(seed)

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        """(N, A, 5) poses in radians for the next step."""
        raise NotImplementedError

    def act(self, env: PolicyEnv, observations: dict[str, Any] | None = None) -> np.ndarray:
        """(N, A, 5) actions of the env's action space that reach :meth:`next_poses`."""
        return env.to_action(self.next_poses(env))

    def describe(self, env: PolicyEnv) -> dict[str, Any]:
        """Per-env facts a report should state (e.g. the hemisphere radius per scene)."""
        return {}

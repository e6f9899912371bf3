"""The drone's action spaces: maps between actions and absolute poses (x, y, z, pitch, yaw), and flown paths.

:class:`PoseSpace` holds the bounds of the 5-D absolute pose (``ActionConfig``, radians inside) and four
action kinds that reach poses in them: the paper's continuous box, the released code's multidiscrete grid,
the orbit box (a move around the building) and Scan-RL's 3-D hemisphere box (a view on the hemisphere).
It is host code (numpy) and knows nothing of the simulator: the env passes it the drones' current poses
and the scenes' hemisphere radii where the orbit and hemisphere actions need them. :class:`SeparationRule`
keeps the drones of one scene apart (host code too: a scene has a few drones).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from nbvtai.config import EnvConfig
from nbvtai.geometry.camera import look_at_pose
from nbvtai.geometry.spherical import position_to_spherical, spherical_to_position


class PoseSpace:
    """Bounds of the 5-D absolute pose and the maps between actions and poses (radians inside).

    Three action kinds reach the same poses. 'continuous' (the paper) maps Box [-1, 1]^5 linearly to
    the bounds of (x, y, z, pitch, yaw); 'multidiscrete' (the released code) indexes a grid in them.
    'orbit' reads Box [-1, 1]^5 as (azimuth step, elevation, radius, pitch offset, yaw offset) about
    the footprint centre at ground level (the origin, or ``centre`` where a placement moved the building):
    the new position lies at the current azimuth plus the step,
    at the given elevation and at radius x the scene's hemisphere radius (clipped to the bounds), and
    the camera looks at the centre turned by the two offsets. In the paper's box the zero action sits
    inside the building and most actions look away from it; in the orbit box every action looks at the
    building and the zero action circles it at the uniform baseline's step, which is what lets a policy
    trained for a CPU budget (under 1 M steps against the paper's 32.8 M) learn in time. The orbit maps
    need the drones' current poses and the scenes' hemisphere radii (``current``, ``radius``), and where a
    building was moved, its footprint centre (``centre``, (..., 3) metres broadcast to the poses; None: the
    origin, the dataset's placement, whose arithmetic stays exactly that of no centre).
    'hemisphere' (Scan-RL's "3-dim hemisphere space") reads Box [-1, 1]^3 as (azimuth over the full
    circle from -180 degrees, elevation, radius scale) with the orbit's elevation and radius ranges: an
    absolute view on the hemisphere looking at the footprint centre; it needs ``radius`` only.

    Args:
        config: the env's settings; only ``config.action`` is read.

    Attributes:
        low, high: (5,) float64 bounds of (x, y, z, pitch, yaw), metres and radians.
        step: (5,) grid step of the multidiscrete action, metres and radians.
        nvec: (5,) grid points per dimension of the multidiscrete action (yaw's upper end excluded).
        action_dims: values per action, 3 for the hemisphere action, else 5.
        orbit_low, orbit_high: (5,) ranges of the orbit action's (azimuth step, elevation, radius scale,
            pitch offset, yaw offset), radians except the radius scale.
    """

    def __init__(self, config: EnvConfig):
        a = config.action
        self.low = np.array(
            [a.x_m[0], a.y_m[0], a.z_m[0], math.radians(a.pitch_deg[0]), math.radians(a.yaw_deg[0])], np.float64
        )
        self.high = np.array(
            [a.x_m[1], a.y_m[1], a.z_m[1], math.radians(a.pitch_deg[1]), math.radians(a.yaw_deg[1])], np.float64
        )
        if not np.all(self.high > self.low):
            raise ValueError("action bounds: every upper bound must exceed its lower bound")
        self.kind = a.kind
        steps = np.array(
            [
                a.position_step_m,
                a.position_step_m,
                a.position_step_m,
                math.radians(a.pitch_step_deg),
                math.radians(a.yaw_step_deg),
            ]
        )
        self.step = steps
        self.orbit_low = np.radians(
            [a.orbit_azimuth_step_deg[0], a.orbit_elevation_deg[0], 0.0, -a.orbit_offset_deg, -a.orbit_offset_deg]
        )
        self.orbit_high = np.radians(
            [a.orbit_azimuth_step_deg[1], a.orbit_elevation_deg[1], 0.0, a.orbit_offset_deg, a.orbit_offset_deg]
        )
        self.orbit_low[2], self.orbit_high[2] = a.orbit_radius_scale
        # The hemisphere action reads the orbit's elevation and radius ranges (1 and 2) only.
        ranges = {"orbit": slice(None), "hemisphere": slice(1, 3)}.get(self.kind)
        if ranges is not None and not np.all(self.orbit_high[ranges] > self.orbit_low[ranges]):
            raise ValueError(f"{self.kind} action: every range's upper end must exceed its lower end")
        if self.kind == "orbit" and self.orbit_high[0] - self.orbit_low[0] > 2.0 * math.pi:
            raise ValueError("orbit action: the azimuth step range must not exceed 360 degrees")
        # Yaw is periodic: its upper end is the lower end again, so the grid excludes it.
        counts = np.floor((self.high - self.low) / steps + 1e-6).astype(np.int64) + 1
        counts[4] = max(1, int(round((self.high[4] - self.low[4]) / steps[4])))
        self.nvec = counts
        self.action_dims = 3 if self.kind == "hemisphere" else 5

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(:attr:`low`, :attr:`high`), the pose bounds (metres, radians)."""
        return self.low, self.high

    def action_space(self) -> spaces.Space:
        """One drone's action space: Box [-1, 1]^5 ('continuous', 'orbit'), Box [-1, 1]^3 ('hemisphere') or
        MultiDiscrete(``nvec``)."""
        if self.kind in ("continuous", "orbit", "hemisphere"):
            return spaces.Box(-1.0, 1.0, shape=(self.action_dims,), dtype=np.float32)
        return spaces.MultiDiscrete(self.nvec.astype(np.int64))

    def to_pose(
        self,
        actions: np.ndarray,
        current: np.ndarray | None = None,
        radius: np.ndarray | None = None,
        centre: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Map actions (..., :attr:`action_dims`) to poses (..., 5) float32 (radians); also return which were
        clipped.

        ``current`` (..., 5) poses and ``radius`` (broadcast to ``actions[..., 0]``, metres) are the
        orbit action's context: the drones' poses before the move and their scenes' hemisphere radii (the
        hemisphere action reads ``radius`` only); ``centre`` (..., 3) the footprint centre both fly about.
        """
        actions = np.asarray(actions, dtype=np.float64)
        if self.kind == "hemisphere":
            clipped = np.any((actions < -1.0) | (actions > 1.0), axis=-1)
            return self._hemisphere_to_pose(np.clip(actions, -1.0, 1.0), radius, centre), clipped
        if self.kind == "orbit":
            clipped = np.any((actions < -1.0) | (actions > 1.0), axis=-1)
            return self._orbit_to_pose(np.clip(actions, -1.0, 1.0), current, radius, centre), clipped
        if self.kind == "continuous":
            clipped = np.any((actions < -1.0) | (actions > 1.0), axis=-1)
            unit = (np.clip(actions, -1.0, 1.0) + 1.0) / 2.0
            poses = self.low + unit * (self.high - self.low)
        else:
            index = np.rint(actions)
            clipped = np.any((index < 0) | (index > self.nvec - 1), axis=-1)
            index = np.clip(index, 0, self.nvec - 1)
            poses = self.low + index * self.step
        return poses.astype(np.float32), clipped

    def to_action(
        self,
        poses: np.ndarray,
        current: np.ndarray | None = None,
        radius: np.ndarray | None = None,
        centre: np.ndarray | None = None,
    ) -> np.ndarray:
        """The action (..., :attr:`action_dims`) that reaches ``poses`` (..., 5) in radians; yaw is wrapped into
        its range first.

        For the orbit action (context as in :meth:`to_pose`) a pose outside the orbit's ranges gets the
        action of the nearest reachable one; the hemisphere action gets the view at the pose's position
        (clipped to its ranges), which looks at the centre whatever the pose's pitch and yaw.
        """
        if self.kind == "hemisphere":
            return self._pose_to_hemisphere(poses, radius, centre)
        if self.kind == "orbit":
            return self._pose_to_orbit(poses, current, radius, centre)
        poses = np.asarray(poses, dtype=np.float64).copy()
        poses[..., 4] = self._wrap_yaw(poses[..., 4])
        if self.kind == "continuous":
            unit = (poses - self.low) / (self.high - self.low)
            return np.clip(unit * 2.0 - 1.0, -1.0, 1.0).astype(np.float32)
        index = np.rint((poses - self.low) / self.step)
        index[..., 4] = np.mod(index[..., 4], self.nvec[4])
        return np.clip(index, 0, self.nvec - 1).astype(np.int64)

    def _wrap_yaw(self, yaw: np.ndarray) -> np.ndarray:
        """Yaw (radians) wrapped into the bounds' period, [low, low + span)."""
        return self.low[4] + np.mod(yaw - self.low[4], self.high[4] - self.low[4])

    def _hemisphere_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper ends (3,) of the hemisphere action's (azimuth, elevation, radius scale)."""
        low = np.array([-math.pi, self.orbit_low[1], self.orbit_low[2]])
        high = np.array([math.pi, self.orbit_high[1], self.orbit_high[2]])
        return low, high

    def _hemisphere_to_pose(
        self, actions: np.ndarray, radius: np.ndarray | None, centre: np.ndarray | None
    ) -> np.ndarray:
        if radius is None:
            raise ValueError("the hemisphere action needs the scenes' hemisphere radii")
        low, high = self._hemisphere_ranges()
        azimuth, elevation, scale = np.moveaxis(low + (actions + 1.0) / 2.0 * (high - low), -1, 0)
        offset = spherical_to_position(scale * np.asarray(radius, np.float64), elevation, azimuth)
        position = _from_centre(offset, centre)
        return self._looking_at_centre(np.clip(position, self.low[:3], self.high[:3]), centre)

    def _pose_to_hemisphere(
        self, poses: np.ndarray, radius: np.ndarray | None, centre: np.ndarray | None
    ) -> np.ndarray:
        if radius is None:
            raise ValueError("the hemisphere action needs the scenes' hemisphere radii")
        distance, elevation, azimuth = position_to_spherical(_to_centre(np.asarray(poses, np.float64)[..., :3], centre))
        low, high = self._hemisphere_ranges()
        azimuth = np.mod(azimuth + math.pi, 2.0 * math.pi) - math.pi
        values = np.stack([azimuth, elevation, distance / np.asarray(radius, np.float64)], axis=-1)
        return np.clip((values - low) / (high - low) * 2.0 - 1.0, -1.0, 1.0).astype(np.float32)

    def _looking_at_centre(
        self,
        position: np.ndarray,
        centre: np.ndarray | None,
        pitch_offset: np.ndarray | float = 0.0,
        yaw_offset: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """Poses (..., 5) float32 at ``position`` (..., 3) looking at the footprint centre at ground level (the
        origin where ``centre`` is None), turned by the offsets (radians); pitch is clipped to its bounds, yaw
        wrapped into them."""
        look = look_at_pose(position, _centre_like(position, centre)).astype(np.float64)
        pitch = np.clip(look[..., 3] + pitch_offset, self.low[3], self.high[3])
        yaw = self._wrap_yaw(look[..., 4] + yaw_offset)
        return np.concatenate([position, pitch[..., None], yaw[..., None]], axis=-1).astype(np.float32)

    def _orbit_context(
        self, current: np.ndarray | None, radius: np.ndarray | None, centre: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        if current is None or radius is None:
            raise ValueError("the orbit action needs the current poses and the scenes' hemisphere radii")
        current = _to_centre(np.asarray(current, np.float64)[..., :3], centre)
        return np.arctan2(current[..., 1], current[..., 0]), np.asarray(radius, np.float64)

    def _orbit_to_pose(
        self, actions: np.ndarray, current: np.ndarray | None, radius: np.ndarray | None, centre: np.ndarray | None
    ) -> np.ndarray:
        azimuth_now, radius = self._orbit_context(current, radius, centre)
        unit = (actions + 1.0) / 2.0
        step, elevation, scale, pitch_offset, yaw_offset = np.moveaxis(
            self.orbit_low + unit * (self.orbit_high - self.orbit_low), -1, 0
        )
        position = _from_centre(spherical_to_position(scale * radius, elevation, azimuth_now + step), centre)
        position = np.clip(position, self.low[:3], self.high[:3])
        return self._looking_at_centre(position, centre, pitch_offset, yaw_offset)

    def _pose_to_orbit(
        self, poses: np.ndarray, current: np.ndarray | None, radius: np.ndarray | None, centre: np.ndarray | None
    ) -> np.ndarray:
        azimuth_now, radius = self._orbit_context(current, radius, centre)
        poses = np.asarray(poses, np.float64)
        position = poses[..., :3]
        look = look_at_pose(position, _centre_like(position, centre)).astype(np.float64)
        distance, elevation, azimuth = position_to_spherical(_to_centre(position, centre))
        step = self._azimuth_step(azimuth_now, azimuth)
        scale = distance / radius
        pitch_offset = poses[..., 3] - look[..., 3]
        yaw_offset = np.mod(poses[..., 4] - look[..., 4] + math.pi, 2.0 * math.pi) - math.pi
        values = np.stack([step, elevation, scale, pitch_offset, yaw_offset], axis=-1)
        unit = (values - self.orbit_low) / (self.orbit_high - self.orbit_low)
        return np.clip(unit * 2.0 - 1.0, -1.0, 1.0).astype(np.float32)

    def _azimuth_step(self, azimuth_from: np.ndarray, azimuth_to: np.ndarray) -> np.ndarray:
        """The orbit's azimuth step (radians) between two azimuths, read in the 360 degrees that start at the
        step range's lower end; for the hemisphere action, the shorter way round (from -180 degrees)."""
        lowest = -math.pi if self.kind == "hemisphere" else self.orbit_low[0]
        return lowest + np.mod(azimuth_to - azimuth_from - lowest, 2.0 * math.pi)

    def orbit_path(
        self, start: np.ndarray, end: np.ndarray, segments: int = 12, centre: np.ndarray | None = None
    ) -> np.ndarray:
        """Waypoints (..., segments + 1, 3) of an orbit move from ``start`` to ``end`` positions (..., 3), metres.

        An orbit move flies around the building, not through it: azimuth (by the step the action took; a
        hemisphere move the shorter way round), elevation and distance from the footprint centre (``centre``
        (..., 3), None: the origin) change linearly along the way.
        """
        start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
        distance0, elevation0, azimuth0 = position_to_spherical(_to_centre(start, centre))
        distance1, elevation1, azimuth1 = position_to_spherical(_to_centre(end, centre))
        step = self._azimuth_step(azimuth0, azimuth1)
        s = np.linspace(0.0, 1.0, segments + 1)
        path = spherical_to_position(
            distance0[..., None] + s * (distance1 - distance0)[..., None],
            elevation0[..., None] + s * (elevation1 - elevation0)[..., None],
            azimuth0[..., None] + s * step[..., None],
        )
        if centre is not None:
            path = path + np.asarray(centre, np.float64)[..., None, :]
        path = np.clip(path, self.low[:3], self.high[:3])
        path[..., 0, :], path[..., -1, :] = start, end
        return path

    def move_path(self, start: np.ndarray, end: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:
        """Waypoints (..., W, 3) metres of the moves from ``start`` to ``end`` positions (..., 3): the straight
        segment (W = 2) for the box and grid actions, the arc around the building (:meth:`orbit_path`, about
        ``centre``) for the orbit and hemisphere actions."""
        if self.kind not in ("orbit", "hemisphere"):
            return np.stack([np.asarray(start, np.float64), np.asarray(end, np.float64)], axis=-2)
        return self.orbit_path(start, end, centre=centre)

    def normalize(self, poses: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:
        """Poses (..., 5) in radians to [-1, 1] over the bounds (the observation's pose history); with ``centre``
        (..., 3) their positions relative to the footprint centre, so that a moved building's history reads
        as the unmoved one's."""
        poses = np.asarray(poses, np.float64)
        if centre is not None:
            poses = np.concatenate([_to_centre(poses[..., :3], centre), poses[..., 3:]], axis=-1)
        unit = (poses - self.low) / (self.high - self.low)
        return np.clip(unit * 2.0 - 1.0, -1.0, 1.0).astype(np.float32)


def _to_centre(position: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """Positions (..., 3) relative to the footprint centre; unchanged (not even a subtraction) for None."""
    return position if centre is None else position - np.asarray(centre, np.float64)


def _from_centre(offset: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """Offsets (..., 3) from the footprint centre back to positions; unchanged for None."""
    return offset if centre is None else offset + np.asarray(centre, np.float64)


def _centre_like(position: np.ndarray, centre: np.ndarray | None) -> np.ndarray:
    """The look-at target of each position (..., 3): the footprint centre, or the origin for None."""
    if centre is None:
        return np.zeros_like(position)
    return np.broadcast_to(np.asarray(centre, np.float64), np.shape(position))


def closest_approach_m(path: np.ndarray, other: np.ndarray) -> np.ndarray:
    """(...,) smallest distance in metres between two drones that fly the paths ``path`` and ``other`` (..., W, 3)
    at the same pace: both leave their first waypoint together and reach each waypoint together.

    Along a leg both move linearly in time, so their difference d(s) = d0 + s (d1 - d0), s in [0, 1], is
    closest to zero at s* = -d0 . (d1 - d0) / |d1 - d0|^2 clipped to [0, 1]. W = 1 compares the two points.
    """
    relative = np.asarray(path, np.float64) - np.asarray(other, np.float64)
    if relative.shape[-2] == 1:
        return np.linalg.norm(relative[..., 0, :], axis=-1)
    start, change = relative[..., :-1, :], np.diff(relative, axis=-2)
    squared = (change * change).sum(axis=-1)
    along = np.where(squared > 0.0, -(start * change).sum(axis=-1) / np.where(squared > 0.0, squared, 1.0), 0.0)
    nearest = start + np.clip(along, 0.0, 1.0)[..., None] * change
    return np.linalg.norm(nearest, axis=-1).min(axis=-1)


class SeparationRule:
    """Drones of one scene may not come closer than ``drones.min_separation_m`` (centre to centre).

    A move is checked as ``collision.check`` checks one: 'path' compares the flights (each drone flies its
    :meth:`PoseSpace.move_path` while the others fly theirs at the same pace, :func:`closest_approach_m`),
    'pose' only the new positions. The drones are taken in their index order: drone a's move is compared with
    the moves of drones 0..a-1 as the rule left them (a blocked drone holds its position) and with the current
    positions of drones a+1.., which have not moved yet; the move that would come too close is blocked, as a
    colliding move is. So two drones sent to one point: the second holds. Drones exactly at the bound are
    allowed. Holding the later drones at their current positions is cautious (a drone cannot take the place
    another leaves in the same step) and keeps every pair apart whichever moves are blocked.

    Args:
        config: the env's settings; ``drones.min_separation_m`` and ``collision.check`` are read.
        pose_space: the env's action map (the paths its moves fly).
    """

    def __init__(self, config: EnvConfig, pose_space: PoseSpace):
        self.min_separation_m = float(config.drones.min_separation_m)
        self.check = config.collision.check
        self.pose_space = pose_space

    def paths(self, start: np.ndarray, end: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:
        """Waypoints (..., W, 3) metres that moves from ``start`` to ``end`` (..., 3) are checked along: the flown
        path ('path', an arc about ``centre`` for the orbit and hemisphere actions), or the new position alone
        (W = 1, 'pose')."""
        if self.check == "pose":
            return np.asarray(end, np.float64)[..., None, :]
        return self.pose_space.move_path(start, end, centre)

    def holding(self, position: np.ndarray, waypoints: int) -> np.ndarray:
        """The path (..., W, 3) of a drone that holds ``position`` (..., 3) while others fly W waypoints."""
        position = np.asarray(position, np.float64)[..., None, :]
        return np.repeat(position, waypoints, axis=-2)

    def too_close(self, paths: np.ndarray, others: np.ndarray) -> np.ndarray:
        """(N, C) whether each of C candidate paths (N, C, W, 3) of one drone comes closer than the bound to any
        of B other drones' paths (N, B, W, 3); False for all where B = 0 or the rule is off (a bound of 0)."""
        n, c = paths.shape[:2]
        if others.shape[1] == 0 or self.min_separation_m <= 0.0:
            return np.zeros((n, c), bool)
        distance = closest_approach_m(paths[:, :, None], others[:, None])  # (N, C, B)
        return (distance < self.min_separation_m).any(axis=-1)

    def blocked(
        self, start: np.ndarray, end: np.ndarray, moving: np.ndarray, centre: np.ndarray | None = None
    ) -> np.ndarray:
        """(N, A) the moves from ``start`` to ``end`` (N, A, 3) metres that the rule blocks, drone by drone in
        index order; ``moving`` (N, A) says which drones move at all (the others hold ``start``); ``centre``
        as in :meth:`paths`."""
        n, a = np.shape(moving)
        paths = self.paths(start, end, centre)
        held = self.holding(start, paths.shape[-2])
        resolved = np.where(np.asarray(moving)[..., None, None], paths, held)
        blocked = np.zeros((n, a), bool)
        for drone in range(a):
            others = np.concatenate([resolved[:, :drone], held[:, drone + 1 :]], axis=1)
            blocked[:, drone] = moving[:, drone] & self.too_close(paths[:, drone : drone + 1], others)[:, 0]
            resolved[blocked[:, drone], drone] = held[blocked[:, drone], drone]
        return blocked

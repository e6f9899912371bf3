"""Typed settings for every part of nbvtai, loaded strictly from YAML.

Every field has a one-line docstring (the string literal under it) that gives its unit. Loading is
strict: an unknown key, a value of the wrong type or a value out of range is a :class:`ConfigError`
that names the key and the file, never a silent default or a failure deep inside a kernel. A field's
range is declared with its type, ``Annotated[int, AtLeast(1)]``; a bound may name a sibling field
(``Above("near_m")``). Defaults are the paper's (see ``docs/paper.md``), and these dataclasses are the
only place they are written: a config file states what differs from them.

A config file may start from another one: ``base: train_cpu.yaml`` names a file of the same kind (a path
relative to the naming file's folder), which is loaded first, with its own base before it; the file's keys
are then merged over it, a nested mapping key by key and any other value replacing the base's. A block of
settings inside a file may name a base of its own kind the same way, which is how a training file takes
its environment from an EnvConfig file::

    base: train_cpu.yaml          # a TrainConfig file: every key below overrides it
    env:
      base: paper.yaml            # an EnvConfig file: this block starts from it
      collision: {check: path}    # and overrides it
    ppo: {learning_rate: 3.0e-5}

Such a block is first built from its base and its own keys, then merged over what the file's base gave
for it. A file that is, through its bases, its own base is an error naming the files of the cycle; an
error inside a base names the base file and the key there (after the file and key that named it), and a
value out of range names the file that set it. Paths inside the settings are merged as written (a
TrainConfig's ``dataset`` is relative to the working directory whichever file sets it).
"""

from __future__ import annotations

import dataclasses
import math
import operator
import os
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, TypeVar

import yaml


class ConfigError(ValueError):
    """A setting that is unknown, of the wrong type, or out of range; the message names key and file."""


@dataclass(frozen=True)
class _Bound:
    """A range rule of a numeric setting, or of each number of a tuple setting.

    ``bound`` is a number, or the name of a sibling field of the same dataclass (e.g. ``far_m`` is
    ``Above("near_m")``).
    """

    bound: float | str
    words: ClassVar[str]
    holds: ClassVar[Callable[[Any, Any], bool]]

    def problem(self, value: Any, config: Any, key: str, prefix: str) -> str | None:
        """``None`` when ``value`` (the setting at ``key``) keeps the rule, else what is wrong with it."""
        if value is None:  # an optional setting that is off
            return None
        if isinstance(self.bound, str):
            bound = getattr(config, self.bound)
            named = f"{prefix}{self.bound} ({bound!r})"
        else:
            bound, named = self.bound, repr(self.bound)
        items = enumerate(value) if isinstance(value, tuple) else [(None, value)]
        for index, item in items:
            if not self.holds(item, bound):
                where = key if index is None else f"{key}[{index}]"
                return f"key '{where}' must be {self.words} {named}, got {item!r}"
        return None


class AtLeast(_Bound):
    """The setting is at least ``bound``."""

    words, holds = "at least", operator.ge


class AtMost(_Bound):
    """The setting is at most ``bound``."""

    words, holds = "at most", operator.le


class Above(_Bound):
    """The setting is above ``bound``."""

    words, holds = "above", operator.gt


class Below(_Bound):
    """The setting is below ``bound``."""

    words, holds = "below", operator.lt


@dataclass(frozen=True)
class Increasing:
    """A (lower, upper) pair whose lower end lies below its upper end, at most ``max_span`` apart."""

    max_span: float | None = None

    def problem(self, value: Any, config: Any, key: str, prefix: str) -> str | None:
        """``None`` when the pair ``value`` (the setting at ``key``) is ordered, else what is wrong with it."""
        lower, upper = value
        if not lower < upper:
            return f"key '{key}' must be a (lower, upper) pair with its lower end below its upper end, got {value!r}"
        if self.max_span is not None and upper - lower > self.max_span:
            return f"key '{key}' must span at most {self.max_span!r}, got {value!r}"
        return None


@dataclass
class CameraConfig:
    """The drone's pinhole camera (docs/design.md: square pixels, horizontal FOV, principal point centred)."""

    depth_width: Annotated[int, AtLeast(1)] = 400
    """Depth image width in pixels (the paper's camera is 400 x 400)."""
    depth_height: Annotated[int, AtLeast(1)] = 400
    """Depth image height in pixels."""
    fov_deg: Annotated[float, Above(0.0), Below(180.0)] = 90.0
    """Horizontal field of view in degrees."""
    gray_size: Annotated[int, AtLeast(1)] = 64
    """Side of the square grayscale view in pixels, rendered at this resolution."""
    near_m: Annotated[float, Above(0.0)] = 0.001
    """Near clipping distance along the ray in metres."""
    far_m: Annotated[float, Above("near_m")] = 50.0
    """Far clipping distance in metres; depth beyond it reads as no hit (0)."""
    rgb: bool = False
    """Also render the grayscale view's RGB twin (G x G x 3 uint8, textured meshes in colour); off: no
    colour is rendered, so nothing slows down for a run that needs none."""


@dataclass
class OccupancyConfig:
    """Log-odds occupancy grid (supplement, Table 1)."""

    shape: Annotated[tuple[int, int, int], AtLeast(1)] = (20, 20, 20)
    """Voxels along x, y, z."""
    bounds: Literal["scene", "workspace"] = "scene"
    """'scene': the building's bounding box plus margin (GenNBV); 'workspace': the action bounds."""
    margin_m: Annotated[float, AtLeast(0.0)] = 0.5
    """Margin added around the scene's bounding box in metres (x, y on both sides, z on top)."""
    l_free: Annotated[float, AtMost(0.0)] = -0.01
    """Log-odds added to every voxel a ray passes through (log p(z|v=0) of the supplement)."""
    l_occ: Annotated[float, Above(0.0)] = 0.2
    """Log-odds added to the voxel of the hit point (C' x 0.01 with C' = 20); ignored when
    ``occupancy_ratio`` is set."""
    occupancy_ratio: Annotated[float | None, Above(0.0)] = None
    """The supplement's C': when set, the hit voxel gets l_occ = C' x |l_free| and the ``l_occ`` key is
    ignored; None: ``l_occ`` as given."""
    l_min: Annotated[float, AtMost(0.0)] = -2.0
    """Lower clamp of the log-odds."""
    l_max: Annotated[float, AtLeast(0.0)] = 3.5
    """Upper clamp of the log-odds."""
    occupied_threshold: Annotated[float, Below("l_max")] = 0.5
    """A voxel with log-odds above this is occupied."""
    free_threshold: Annotated[float, Above("l_min"), AtMost("occupied_threshold")] = 0.0
    """A voxel with log-odds below this is free; between the thresholds it is unknown."""
    integrate_ground: bool = False
    """Also integrate rays that hit the ground plane (the paper integrates building hits only)."""
    carve_misses: bool = False
    """Also carve free space along rays that hit nothing, up to the far distance."""
    observation: Literal["state", "probability", "both"] = "state"
    """What the grid observation holds after the voxel centre x, y, z: 'state' the state in {-1, 0, 1}
    (the released code's), 'probability' the occupancy probability 1 / (1 + exp(-L)) (the supplement's
    "occupancy possibility"), 'both' the state and then the probability (5 channels)."""

    @property
    def hit_log_odds(self) -> float:
        """The log-odds the hit voxel of a ray gets: C' x |l_free| when ``occupancy_ratio`` is set, else ``l_occ``."""
        if self.occupancy_ratio is None:
            return self.l_occ
        return self.occupancy_ratio * abs(self.l_free)


@dataclass
class CoverageConfig:
    """Coverage of the ground-truth surface voxels."""

    voxel_size_m: Annotated[float, Above(0.0)] = 0.1
    """Edge of a coverage voxel in metres; see docs/design.md on matching it to the depth resolution."""
    completion_ratio: Annotated[float, Above(0.0), AtMost(1.0)] = 0.99
    """Coverage ratio at which an episode is complete."""


@dataclass
class ActionConfig:
    """The 5-D absolute pose action (x, y, z, pitch, yaw)."""

    kind: Literal["continuous", "multidiscrete", "orbit", "hemisphere"] = "continuous"
    """'continuous': Box [-1, 1]^5 mapped to the bounds (paper); 'multidiscrete': the released grid;
    'orbit': Box [-1, 1]^5 read as a move around the building (see the ``orbit_*`` fields); 'hemisphere':
    Box [-1, 1]^3 read as a view on the hemisphere (Scan-RL's 3-D action: azimuth over the full circle,
    elevation in ``orbit_elevation_deg``, distance in ``orbit_radius_scale``), looking at the building."""
    x_m: Annotated[tuple[float, float], Increasing()] = (-12.0, 12.0)
    """Bounds of x in metres."""
    y_m: Annotated[tuple[float, float], Increasing()] = (-12.0, 12.0)
    """Bounds of y in metres."""
    z_m: Annotated[tuple[float, float], Increasing()] = (0.1, 12.0)
    """Bounds of z (height) in metres."""
    pitch_deg: Annotated[tuple[float, float], Increasing(), AtLeast(-90.0), AtMost(90.0)] = (-90.0, 90.0)
    """Bounds of pitch in degrees; +90 looks straight down."""
    yaw_deg: Annotated[tuple[float, float], Increasing(max_span=360.0)] = (-180.0, 180.0)
    """Bounds of yaw in degrees (counter-clockwise from +x), the upper end excluded."""
    position_step_m: Annotated[float, Above(0.0)] = 0.2
    """Grid step of x, y, z in metres for the multidiscrete action."""
    pitch_step_deg: Annotated[float, Above(0.0)] = 15.0
    """Grid step of pitch in degrees for the multidiscrete action."""
    yaw_step_deg: Annotated[float, Above(0.0)] = 30.0
    """Grid step of yaw in degrees for the multidiscrete action."""
    orbit_azimuth_step_deg: Annotated[tuple[float, float], Increasing(max_span=360.0)] = (-30.0, 150.0)
    """Orbit action 0: the azimuth step about the footprint centre from the current position (degrees,
    counter-clockwise). Its midpoint, 60 degrees, is the uniform baseline's step, so the zero action circles."""
    orbit_elevation_deg: Annotated[tuple[float, float], Increasing(), AtLeast(0.0), AtMost(90.0)] = (10.0, 75.0)
    """Orbit action 1 (hemisphere action 1): elevation of the new position seen from the footprint centre at
    ground level (degrees)."""
    orbit_radius_scale: Annotated[tuple[float, float], Increasing(), Above(0.0)] = (0.9, 1.3)
    """Orbit action 2 (hemisphere action 2): distance from the footprint centre as a multiple of the scene's
    hemisphere radius."""
    orbit_offset_deg: Annotated[float, Above(0.0), AtMost(180.0)] = 30.0
    """Orbit actions 3 and 4: pitch and yaw offsets (+- degrees) from looking at the footprint centre."""


@dataclass
class RewardConfig:
    """Per-step reward of the released code, plus the paper's collision penalty."""

    coverage_gain_scale: Annotated[float, Above(0.0)] = 20.0
    """Reward per unit of coverage-ratio gain (ratio in [0, 1])."""
    step_penalty_after: Annotated[int, AtLeast(0)] = 30
    """Steps up to this one carry no step penalty."""
    first_step_penalty: Annotated[float, AtMost(0.0)] = -0.1
    """Penalty of the first penalised step (step 31 by default)."""
    step_penalty: Annotated[float, AtMost(0.0)] = -0.2
    """Penalty of every later step."""
    completion_bonus: Annotated[float, AtLeast(0.0)] = 1.0
    """Bonus when coverage reaches the completion ratio."""
    collision_penalty: Annotated[float, AtMost(0.0)] = -1.0
    """Reward of a colliding move."""


@dataclass
class EpisodeConfig:
    """How an episode starts and ends."""

    max_steps: Annotated[int, AtLeast(1)] = 100
    """Views per episode at most (training)."""
    start_pose: tuple[float, float, float, float, float] = (0.0, 0.0, 10.1, 90.0, 0.0)
    """First view: x, y, z in metres, pitch and yaw in degrees (default: looking straight down)."""
    random_start: bool = False
    """Start each episode from a random collision-free pose instead of start_pose."""
    gray_history: Annotated[int, AtLeast(1)] = 5
    """Grayscale views kept in the observation (M)."""
    rgb_history: Annotated[int, AtLeast(0)] = 0
    """RGB views kept in the observation (Scan-RL's representation: 6), as an ``rgb`` entry of 3 x this
    many channels (uint8); needs ``camera.rgb``. 0: no RGB entry."""
    include_depth: bool = False
    """Add the last depth image to the observation."""
    depth_obs_size: Annotated[int, AtLeast(1)] = 64
    """Side in pixels of the depth observation, when included."""


@dataclass
class CollisionConfig:
    """The drone as a sphere, checked along its move or at its new pose."""

    check: Literal["path", "pose"] = "path"
    """'path': the sphere flies the move (the straight segment, or the orbit's arc) and collides where any
    point of it comes too close; 'pose': the drone is teleported (the paper and its code), so only the new
    pose is tested, against the building (closer than the radius, or inside it) and the ground."""
    drone_radius_m: Annotated[float, Above(0.0)] = 0.3
    """Radius of the drone's sphere in metres."""
    on_collision: Literal["terminate", "refuse"] = "terminate"
    """'terminate' ends the episode; 'refuse' keeps the drone at its previous pose."""
    sdf_cell_m: Annotated[float, Above(0.0)] = 0.25
    """Not read: the checker takes the cell of the dataset's distance field (``PreprocessParams.sdf_cell_m``,
    recorded in each sdf.npz). Kept so that configs which set it still load."""


@dataclass
class DronesConfig:
    """How several drones of one scene keep apart (``BatchedNBVEnv(num_drones=K)``, ``nbv eval --drones K``)."""

    min_separation_m: Annotated[float, AtLeast(0.0)] = 2.0
    """Closest two drones of one scene may come, metres, between their centres; a move that would bring a drone
    closer to another is blocked as a colliding one is (``collision.on_collision``), checked as
    ``collision.check`` checks a move (along both flights, or at the new poses). 2 m leaves 1.4 m between two
    spheres of the default 0.3 m radius, a margin for position error and rotor wash; 0 turns the rule off. Not
    read with one drone."""


@dataclass
class SceneConfig:
    """Where each episode places the building in the world (placement randomization, Hestia's robustness test).

    At every reset the building is moved by an offset drawn uniformly in x and y within +-``offset_m`` and
    turned about the vertical axis through the world origin by a yaw drawn uniformly within +-``yaw_deg``
    (world = R(yaw) scene + offset). The drones, their actions and the occupancy grid are in the world frame;
    the ground is the same plane. The start pose, the orbit and hemisphere actions and the observation's
    positions are read from the moved footprint's centre (``BatchedNBVEnv.footprint_centres``); the pose
    bounds stay where they are. 0 and 0 (the default) is the dataset's own placement: the building's
    footprint centred on the origin."""

    offset_m: Annotated[float, AtLeast(0.0)] = 0.0
    """Bound of the building's offset in metres, x and y each drawn uniformly in [-offset_m, offset_m]."""
    yaw_deg: Annotated[float, AtLeast(0.0), AtMost(180.0)] = 0.0
    """Bound of the building's yaw in degrees, drawn uniformly in [-yaw_deg, yaw_deg]; 180 turns it any way."""


@dataclass
class EnvConfig:
    """Everything the batched environment needs."""

    arch: Literal["auto", "cpu", "cuda", "vulkan"] = "auto"
    """Taichi arch for the simulator."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """Camera."""
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    """Occupancy grid."""
    coverage: CoverageConfig = field(default_factory=CoverageConfig)
    """Coverage."""
    action: ActionConfig = field(default_factory=ActionConfig)
    """Action space."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward."""
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode."""
    collision: CollisionConfig = field(default_factory=CollisionConfig)
    """Collision."""
    drones: DronesConfig = field(default_factory=DronesConfig)
    """Several drones of one scene."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    """Where each episode places the building (offset and yaw drawn at reset)."""
    task: str = "nbv"
    """Name of the registered env class that runs the episodes (``nbvtai.envs.registry``): 'nbv' is
    ``BatchedNBVEnv``, GenNBV's coverage task; a subclass with another reward or ending registers its own
    name (``nbvtai.envs.register_task``) and is chosen here, for ``nbv train`` and ``nbv eval`` alike."""


T = TypeVar("T")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(value: Any, tp: Any, key: str, source: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (lists to tuples, dicts to dataclasses)."""

    def fail(expected: str) -> ConfigError:
        return ConfigError(f"{source}: key '{key}' expects {expected}, got {value!r} ({type(value).__name__})")

    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise fail(f"a mapping ({tp.__name__})")
        return _build(tp, value, source, prefix=key + ".")
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise fail("one of " + ", ".join(repr(c) for c in choices))
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, key, source)
            except ConfigError as error:
                errors.append(error)
        raise fail(" or ".join(_type_name(a) for a in args))
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise fail(f"a list of {len(args)} values")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise fail(f"a list of {len(args)} values")
        return tuple(_convert(v, a, f"{key}[{i}]", source) for i, (v, a) in enumerate(zip(value, args)))
    if origin is list:
        (arg,) = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise fail("a list")
        return [_convert(v, arg, f"{key}[{i}]", source) for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise fail("a mapping")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise fail("true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail("an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail("a number")
        if not math.isfinite(float(value)):
            raise fail("a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise fail("a string")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{source}: key '{key}' has an unsupported type {tp!r}")


def _unknown_key(names: set[str], key: str, source: str, prefix: str) -> ConfigError:
    """The error of a key that no field of the dataclass at ``prefix`` has."""
    return ConfigError(f"{source}: unknown key '{prefix}{key}' (known keys: {', '.join(sorted(names))})")


def _build(cls: type[T], data: dict[str, Any], source: str, prefix: str = "") -> T:
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            raise _unknown_key(names, key, source, prefix)
        kwargs[key] = _convert(value, hints[key], prefix + key, source)
    return cls(**kwargs)


def check_ranges(
    config: Any, source: str = "<config>", prefix: str = "", origins: Mapping[str, str] | None = None
) -> None:
    """Check every range declared on the fields of the config dataclass ``config``, nested ones too.

    ``origins`` maps a dotted key to the file that set it, where that is another file than ``source`` (a
    base file); the error then names that file too.

    Raises:
        ConfigError: the first setting out of range, named by its dotted key (``camera.depth_width``),
            with its value and ``source`` (the file).
    """
    hints = typing.get_type_hints(type(config), include_extras=True)
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            check_ranges(value, source, prefix=f"{prefix}{f.name}.", origins=origins)
        for rule in getattr(hints[f.name], "__metadata__", ()):
            problem = rule.problem(value, config, prefix + f.name, prefix)
            if problem is not None:
                origin = (origins or {}).get(prefix + f.name, source)
                raise ConfigError(f"{source}: {problem}" + ("" if origin == source else f" (set in {origin})"))


def from_dict(cls: type[T], data: dict[str, Any] | None, source: str = "<dict>") -> T:
    """Build the dataclass ``cls`` from a nested dict, strictly (unknown keys, wrong types and ranges raise)."""
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expects a mapping at the top level, got {type(data).__name__}")
    config = _build(cls, data, source)
    check_ranges(config, source)
    return config


BASE_KEY = "base"
"""The key by which a config file, or a block of settings in it, names the file it starts from."""


def read_yaml(path: str | Path, what: str = "config") -> Any:
    """The content of the YAML file ``path``, parsed safely (``yaml.safe_load``: nothing in a file runs code).

    Raises:
        ConfigError: the file cannot be read or is not valid YAML; the message names it (and says that it
            was meant as ``what``: 'config', 'experiment file').
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read {what} ({error.strerror or error})") from error
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from error


def _deep_merge(base: dict[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``new`` merged over it, in place: nested mappings key by key, every other value replaced."""
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _deep_merge(base[key], value)
        else:
            base[key] = value
    return base


_Layers = tuple[dict[str, Any], dict[str, str]]
"""Settings read from a file and its bases: the merged mapping, and the file that set each value (by dotted key
from the mapping's top)."""


def _read_file(cls: type, path: Path, chain: tuple[Path, ...]) -> _Layers:
    """The settings of the config file ``path`` for the dataclass ``cls``, its bases merged under them.

    ``chain`` holds the files whose bases are being read, outermost first (a file met again there is a cycle).
    """
    data = read_yaml(path)
    if data is None:  # an empty file: every setting at its base's value or default
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expects a mapping at the top level, got {type(data).__name__}")
    return _read_block(cls, data, str(path), path.parent, (*chain, path))


def _read_base(cls: type, name: Any, where: str, folder: Path, chain: tuple[Path, ...]) -> _Layers:
    """The settings of the base file ``name`` (relative to ``folder``) that the key ``where`` names."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where} expects the path of a config file ({cls.__name__}), got {name!r}")
    path = Path(os.path.normpath(folder / name))  # configs/train_cpu.yaml, not configs/experiments/../train_cpu.yaml
    resolved = [part.resolve() for part in chain]
    if path.resolve() in resolved:
        cycle = [*chain[resolved.index(path.resolve()) :], path]
        raise ConfigError(f"{where}: the bases form a cycle: {' -> '.join(map(str, cycle))}")
    try:
        return _read_file(cls, path, chain)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from error


def _read_block(
    cls: type, data: dict[str, Any], source: str, folder: Path, chain: tuple[Path, ...], prefix: str = ""
) -> _Layers:
    """One mapping of the file ``source`` for the dataclass ``cls``: the base it names (if any) with the
    mapping's keys merged over it, every key and type checked against ``cls``; ``prefix`` is the mapping's
    dotted place in the file, for errors."""
    names = {f.name for f in dataclasses.fields(cls)}
    if BASE_KEY in names:
        raise TypeError(f"{cls.__name__} has a field '{BASE_KEY}', the key by which config files name their base")
    merged: dict[str, Any] = {}
    origins: dict[str, str] = {}
    if BASE_KEY in data:
        merged, origins = _read_base(cls, data[BASE_KEY], f"{source}: key '{prefix}{BASE_KEY}'", folder, chain)
    hints = typing.get_type_hints(cls)
    for key, value in data.items():
        if key == BASE_KEY:
            continue
        if key not in names:
            raise _unknown_key(names, key, source, prefix)
        if dataclasses.is_dataclass(hints[key]) and isinstance(value, dict):
            value, block_origins = _read_block(hints[key], value, source, folder, chain, f"{prefix}{key}.")
            origins.update({f"{key}.{inner}": origin for inner, origin in block_origins.items()})
        else:
            _convert(value, hints[key], prefix + key, source)  # the type is checked here; the value merges as written
            origins = {inner: origin for inner, origin in origins.items() if not inner.startswith(f"{key}.")}
            origins[key] = source
        _deep_merge(merged, {key: value})
    return merged, origins


def load_config(path: str | Path, cls: type[T] = EnvConfig) -> T:  # type: ignore[assignment]
    """Load a YAML file into the dataclass ``cls`` (default :class:`EnvConfig`), strictly, over the files it
    names as its bases (see the module's docstring).

    Raises:
        ConfigError: the file or a base is missing or not valid YAML, the bases form a cycle, or a key is
            unknown, of the wrong type or out of range; the message names the file and the key.
    """
    path = Path(path)
    data, origins = _read_file(cls, path, ())
    config = _build(cls, data, str(path))
    check_ranges(config, str(path), origins=origins)
    return config


def is_scorer_config(path: str | Path) -> bool:
    """Whether the training config file ``path`` (or a base it starts from) has a ``scorer:`` section: a
    :class:`ScorerTrainConfig` (a learned view scorer's training), not a :class:`TrainConfig` (PPO's)."""
    path = Path(path).resolve()
    seen: set[Path] = set()
    while path not in seen:
        seen.add(path)
        data = read_yaml(path)
        if not isinstance(data, dict):
            return False
        if "scorer" in data:
            return True
        if not isinstance(data.get("base"), str):
            return False
        path = (path.parent / data["base"]).resolve()
    return False


def load_named_config(name: str, naming_file: str | Path, key: str, cls: type[T]) -> T:
    """Load the config file that the key ``key`` of the file ``naming_file`` names (``name``, a path relative to
    that file's folder), as :func:`load_config` does: how an experiment file's ``base`` and ``eval.config`` load.

    Raises:
        ConfigError: as :func:`load_config`, the message starting with the naming file and key.
    """
    naming_file = Path(naming_file)
    where = f"{naming_file}: key '{key}'"
    data, origins = _read_base(cls, name, where, naming_file.parent, (naming_file,))
    source = os.path.normpath(naming_file.parent / name)
    try:
        config = _build(cls, data, source)
        check_ranges(config, source, origins=origins)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from error
    return config


def merge(config: T, overrides: dict[str, Any], source: str = "<overrides>") -> T:
    """Return a copy of ``config`` with nested ``overrides`` applied strictly (nested mappings key by key)."""
    return from_dict(type(config), _deep_merge(to_dict(config), overrides), source=source)


def resolve_config(config: str | Path | EnvConfig | None = None, **overrides: Any) -> EnvConfig:
    """An :class:`EnvConfig` from a YAML path, a config object or None (defaults), plus keyword overrides.

    Overrides are the keyword names a user expects on an env's constructor, each mapped to its place in
    :class:`EnvConfig`: ``depth_size`` (sets both ``camera.depth_width`` and ``camera.depth_height``),
    ``depth_width``, ``depth_height``, ``fov_deg``, ``gray_size``, ``grid_shape``, ``voxel_size_m``,
    ``max_steps``, ``gray_history``, ``rgb``, ``rgb_history``, ``include_depth``, ``random_start``, ``action_kind``,
    ``drone_radius_m``, ``on_collision``, ``offset_m``, ``yaw_deg``, ``arch``. An unknown name is a TypeError; a
    value of the wrong type is a :class:`ConfigError`, as in a YAML file.
    """
    places: dict[str, tuple[str, ...]] = {
        "depth_size": ("camera.depth_width", "camera.depth_height"),
        "depth_width": ("camera.depth_width",),
        "depth_height": ("camera.depth_height",),
        "fov_deg": ("camera.fov_deg",),
        "gray_size": ("camera.gray_size",),
        "grid_shape": ("occupancy.shape",),
        "voxel_size_m": ("coverage.voxel_size_m",),
        "max_steps": ("episode.max_steps",),
        "gray_history": ("episode.gray_history",),
        "rgb": ("camera.rgb",),
        "rgb_history": ("episode.rgb_history",),
        "include_depth": ("episode.include_depth",),
        "random_start": ("episode.random_start",),
        "action_kind": ("action.kind",),
        "drone_radius_m": ("collision.drone_radius_m",),
        "on_collision": ("collision.on_collision",),
        "offset_m": ("scene.offset_m",),
        "yaw_deg": ("scene.yaw_deg",),
        "arch": ("arch",),
    }
    if config is None:
        resolved = EnvConfig()
    elif isinstance(config, EnvConfig):
        resolved = config
    elif isinstance(config, str | Path):
        resolved = load_config(config, EnvConfig)
    else:
        raise TypeError(f"config must be a YAML path, an EnvConfig or None, got {type(config).__name__}")
    nested: dict[str, Any] = {}
    for name, value in overrides.items():
        if name not in places:
            raise TypeError(f"unknown environment option {name!r}; known: {', '.join(sorted(places))}")
        if isinstance(value, tuple):
            value = list(value)
        for dotted in places[name]:
            *path, leaf = dotted.split(".")
            node = nested
            for part in path:
                node = node.setdefault(part, {})
            node[leaf] = value
    return merge(resolved, nested, source="keyword overrides") if nested else resolved


def to_dict(config: Any) -> dict[str, Any]:
    """A plain nested dict (tuples as lists) of a config dataclass, ready for YAML or JSON."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        return value

    return plain(config)


@dataclass
class PPOConfig:
    """Stable-Baselines3 PPO settings; defaults are the released code's."""

    n_steps: Annotated[int, AtLeast(1)] = 128
    """Steps per sub-environment per rollout."""
    batch_size: Annotated[int, AtLeast(2)] = 128
    """Minibatch size in samples."""
    n_epochs: Annotated[int, AtLeast(1)] = 5
    """Optimisation epochs per rollout."""
    learning_rate: Annotated[float, Above(0.0)] = 1e-4
    """Adam learning rate."""
    gamma: Annotated[float, Above(0.0), AtMost(1.0)] = 0.99
    """Discount factor per step."""
    gae_lambda: Annotated[float, AtLeast(0.0), AtMost(1.0)] = 0.95
    """GAE lambda."""
    clip_range: Annotated[float, Above(0.0)] = 0.2
    """PPO clipping of the probability ratio."""
    vf_coef: Annotated[float, AtLeast(0.0)] = 0.8
    """Weight of the value loss."""
    ent_coef: Annotated[float, AtLeast(0.0)] = 0.01
    """Weight of the entropy bonus."""
    max_grad_norm: Annotated[float, Above(0.0)] = 1.0
    """Gradient clipping norm."""
    target_kl: Annotated[float | None, Above(0.0)] = 0.05
    """Stop an update early when the KL divergence exceeds this (None: never)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy, in units of the [-1, 1] action box."""


@dataclass
class PolicyConfig:
    """The policy's network: GenNBV's multi-source state embedding (which sources it sees, how wide it is)
    or Scan-RL's RGB-history encoder."""

    network: Literal["gennbv", "scan-rl"] = "gennbv"
    """'gennbv': the multi-source embedding of grid, grayscale views and pose history (the ``use_*`` keys);
    'scan-rl': Scan-RL's encoder of the RGB history only (``nbvtai.policies.scan_rl``; needs
    ``env.episode.rgb_history``), the ``use_*`` and ``pose_encoding`` keys unread."""
    use_grid: bool = True
    """Occupancy-grid branch f^G."""
    use_gray: bool = True
    """Grayscale-views branch f^S."""
    use_poses: bool = True
    """Action-history branch."""
    embed_dim: Annotated[int, AtLeast(1)] = 256
    """Width of every branch and of the mixed state."""
    grid_channels: Annotated[tuple[int, int], AtLeast(1)] = (16, 32)
    """Channels of f^G's two Conv3d layers (the released network's 16 and 32). Fewer channels also shrink the
    flattened map before its Linear: the update's cost on a CPU (benchmarks/train_step.py)."""
    gray_channels: Annotated[tuple[int, int], AtLeast(1)] = (16, 32)
    """Channels of f^S's two Conv2d layers (the released network's 16 and 32)."""
    head_layers: Annotated[tuple[int, ...], AtLeast(1)] = (256, 256, 256)
    """Hidden layers of the policy and value heads (a 3-layer MLP in the paper)."""
    pose_encoding: Literal["sincos", "distinct"] = "distinct"
    """Code of the pose history: 'distinct' gives distinct poses distinct codes and masks empty slots
    (``nbvtai.policies.gennbv.encode_poses``); 'sincos' is sin/cos of pi x each normalised value, where
    -1 and +1 share a code and an empty slot reads as the box centre, kept for policies trained with it."""
    extractor_precision: Literal["float32", "bfloat16"] = "float32"
    """Arithmetic of the features extractor (``nbvtai.policies.precision``): 'bfloat16' runs its convolutions
    and linear layers under torch's autocast (weights, optimiser, heads and losses stay float32), about 1.7 x
    faster updates on a CPU with AVX-512 BF16; the policy is evaluated with the precision it was trained in."""


@dataclass
class ImitationConfig:
    """Warm start of the policy before PPO: behaviour cloning of a baseline planner (``nbvtai.workflows.imitation``).

    The teacher flies ``episodes`` episodes in every training env; the policy's Gaussian mean is fitted to
    the teacher's actions (squared error in the [-1, 1] box) and its value head to the discounted returns
    of those episodes, so that PPO starts from the teacher's views instead of from the box centre. The
    spread stays ``ppo.log_std_init``.
    """

    teacher: str | None = None
    """A baseline planner's name (``nbv eval --policy`` names; e.g. 'uniform-hemisphere'); None: no warm start."""
    episodes: Annotated[int, AtLeast(1)] = 8
    """Teacher episodes per training env (each of ``env.episode.max_steps`` views)."""
    epochs: Annotated[int, AtLeast(1)] = 10
    """Passes over the teacher's samples."""
    batch_size: Annotated[int, AtLeast(1)] = 256
    """Samples per gradient step."""
    learning_rate: Annotated[float, Above(0.0)] = 3e-4
    """Adam learning rate of the fit."""
    value_weight: Annotated[float, AtLeast(0.0)] = 0.5
    """Weight of the value head's squared error beside the action's."""
    dagger_rounds: Annotated[int, AtLeast(0)] = 0
    """Rounds of DAgger after the first fit: the cloned policy flies (its Gaussian mean) and the teacher labels
    every state it reaches; the samples join the teacher's and the fit continues for ``epochs`` more passes.
    A clone's small errors move it to states the teacher never showed it; these rounds teach it there."""
    dagger_episodes: Annotated[int, AtLeast(1)] = 4
    """Episodes per training env of each DAgger round."""
    freeze_batch_norm: bool = True
    """Keep the grid branch's BatchNorm on the statistics of the teacher's observations during PPO, so that
    the policy PPO optimises is the one that collected its rollouts (``GenNBVExtractor.freeze_batch_norm``)."""


@dataclass
class ScorerConfig:
    """The learned view scorer (``nbvtai.policies.scorer``): its candidate views, the map its features are
    computed on, and its network. Stored in the header of a scorer's policy file."""

    elevations: Annotated[int, AtLeast(1)] = 6
    """Rings of the hemisphere candidates (``nbvtai.policies.baselines.candidate_angles``)."""
    azimuths: Annotated[int, AtLeast(1)] = 16
    """Candidates per hemisphere ring."""
    top_azimuths: Annotated[int, AtLeast(0)] = 4
    """Candidates of the top ring at 85 degrees (0: none)."""
    off_centre: bool = True
    """Add candidates beyond the hemisphere: views at 0.6 and 0.8 of its radius, 15 and 40 degrees above
    the horizon, that look at one of five points off the centre (each side of the footprint and the middle
    of its height), so that a view can look along a wall, into an opening or under an overhang."""
    off_centre_azimuths: Annotated[int, AtLeast(1)] = 8
    """Azimuths of each off-centre look-at point's candidates (5 points x 2 distances x 2 elevations each)."""
    map_shape: Annotated[tuple[int, int, int], AtLeast(4)] = (32, 32, 32)
    """Voxels of the scorer's own occupancy map (the env's grid bounds, finer than its 20^3 observation),
    integrated from the views taken; the features are counted on it."""
    fan_size: Annotated[int, AtLeast(4)] = 32
    """Rays across (and down) each candidate's fan through the map (about one ray per map voxel at 9 m)."""
    hidden: Annotated[int, AtLeast(4)] = 64
    """Width of the scorer's two hidden layers."""
    move_cost_per_m: Annotated[float, AtLeast(0.0)] = 0.0
    """Score subtracted per metre of the move (in units of the scores' spread: 0 ignores the path)."""
    surface_features: bool = False
    """Add two features of the surface still to see: the unknown voxels next to an occupied one (a surface's
    unexplored edge, a wall seen from one side only) that each candidate's fan would reach, as a share of the
    best candidate's and as a log count (``nbvtai.policies.scorer.SURFACE_FEATURES``)."""


@dataclass
class ScorerTrainConfig:
    """Training of a learned view scorer (``nbvtai.workflows.train_scorer``): DAgger rounds of supervised
    ranking onto each candidate's true coverage gain, which only the training reads.

    Round 0 flies the baselines (uniform-hemisphere, random-hemisphere and greedy-ig in turn) and labels
    every candidate of every state they reach with its true gain; each later round flies the scorer of the
    round before (its best candidate, a random one with probability ``explore``) and labels its states. The
    network is fitted to all the states so far after each round and evaluated on ``eval_split``; the best
    round on val is the result."""

    scorer: ScorerConfig = field(default_factory=ScorerConfig)
    """The scorer's candidates, features and network."""
    train_sources: tuple[str, ...] = ("data/default:train",)
    """``DATASET:SPLIT`` of each set of training scenes (a dataset of random shapes may be one)."""
    eval_dataset: str = "data/default"
    """Dataset of the validation split."""
    eval_split: str = "val"
    """Split that picks the round (the test splits are measured once, after, with ``nbv eval``)."""
    eval_views: Annotated[int, AtLeast(2)] = 30
    """Views per validation episode (T)."""
    num_envs: Annotated[int, AtLeast(1)] = 16
    """Scenes flown at once."""
    rounds: Annotated[int, AtLeast(1)] = 4
    """Label-and-fit rounds (the first flies the baselines)."""
    scenes_per_round: Annotated[int, AtLeast(1)] = 128
    """Training scenes flown per round, drawn without replacement from all sources (one episode each)."""
    label_image_size: Annotated[int, AtLeast(8)] = 96
    """Side in pixels of the candidate renders that label the true gains (as ``oracle-greedy``)."""
    label_candidates: Annotated[int, AtLeast(2)] = 48
    """Candidates labelled per state, drawn at random among the allowed ones (the renders cost most of a round)."""
    explore: Annotated[float, AtLeast(0.0), AtMost(1.0)] = 0.2
    """Probability of a random allowed candidate instead of the scorer's best, in the DAgger rounds."""
    epochs: Annotated[int, AtLeast(1)] = 20
    """Passes over all states after each round."""
    batch_states: Annotated[int, AtLeast(1)] = 64
    """States per gradient step."""
    learning_rate: Annotated[float, Above(0.0)] = 1e-3
    """Adam learning rate."""
    temperature: Annotated[float, Above(0.0)] = 0.1
    """Softness of the target ranking: softmax(gain / max gain / temperature) over a state's allowed candidates."""
    seed: Annotated[int, AtLeast(0)] = 0
    """Seed of the scene draws, the exploration and the network's initialisation."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment settings (camera, coverage voxel, episode length) of training and validation."""


@dataclass
class TrainConfig:
    """A training run: data, environment, PPO, network, budget and bookkeeping."""

    dataset: str = "data/default"
    """Dataset folder written by ``nbv preprocess`` (relative paths from the working directory)."""
    train_split: str = "train"
    """Split the training envs draw scenes from."""
    train_scenes: Annotated[int, AtLeast(0)] = 0
    """Train on the first this many training scenes, in their order (0: all of them)."""
    train_sources: tuple[str, ...] = ()
    """``DATASET:SPLIT`` of each set of training scenes, in order, instead of ``dataset``'s ``train_split``
    (a dataset of random shapes may be one, as in the view scorer's training); the periodic evaluation
    stays on ``dataset``'s ``eval_split``."""
    eval_split: str = "val"
    """Split of the periodic evaluation, which picks the best checkpoint: the validation split, so that the
    test split is measured once, after every choice (``nbv eval``)."""
    num_envs: Annotated[int, AtLeast(1)] = 256
    """Scenes simulated at once (SB3 sees num_envs x num_drones sub-environments)."""
    num_drones: Annotated[int, AtLeast(1)] = 1
    """Drones per scene."""
    total_timesteps: Annotated[int, AtLeast(1)] = 32_768_000
    """Training budget in env steps (summed over sub-environments)."""
    seed: Annotated[int, AtLeast(0)] = 0
    """Seed of the envs, the policy initialisation and PPO's sampling."""
    device: str = "auto"
    """Torch device for the network ('auto', 'cpu', 'cuda'); independent of env.arch."""
    checkpoint_every: Annotated[int, AtLeast(1)] = 100_000
    """Write a checkpoint every this many env steps (at the end of a rollout)."""
    eval_every: Annotated[int, AtLeast(0)] = 0
    """Evaluate on eval_split every this many env steps (0: only at the end)."""
    eval_views: Annotated[int, AtLeast(1)] = 30
    """Views per evaluation episode (T)."""
    eval_scenes: Annotated[int, AtLeast(0)] = 0
    """Evaluate on the first this many scenes of eval_split (0: all)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment settings."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """Network settings."""
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    """Warm start by imitating a baseline before PPO (off by default)."""

"""Every policy by name: the baseline planners and the networks a trained policy is built on.

An entry says what a policy is (a planner, built by name for ``nbv eval --policy``, or a network, chosen by
a run config's ``policy.network``), whether its views are drawn at random (``stochastic``: the evaluation
then averages over seeds 0 to 4, the supplement's protocol, instead of seed 0) and whether it reads the
ground truth (``privileged``: the oracles, references for what greedy selection or ordering can reach;
they are given a :class:`nbvtai.policies.base.GroundTruth` and every other policy is not). An entry
names the object that builds it as ``module:attribute``, imported when the policy is built, so that
listing the names (the CLI's help) imports neither Taichi nor torch and no module of a policy imports
another's to be listed. A trained policy file is loaded by ``nbvtai.policies.learned.load_policy`` and
acts through its network's entry.

:func:`register` adds an entry (a planner of one's own, for instance) and :func:`make_planner` builds a
planner by name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from nbvtai.config import PolicyConfig
    from nbvtai.policies.base import Planner


@dataclass(frozen=True)
class PolicyEntry:
    """One registered policy."""

    name: str
    """Its name: ``nbv eval --policy NAME`` for a planner, ``policy.network: NAME`` for a network."""
    kind: Literal["planner", "network"]
    """'planner': built by name with its keyword options; 'network': the features extractor of a trained policy."""
    target: str
    """``module:attribute`` of what builds it: a :class:`nbvtai.policies.base.Planner` subclass, or a function
    from a run config's ``policy`` section to the SB3 features extractor's class and keywords."""
    summary: str
    """One line on what it does, for the CLI's help and the docs."""
    stochastic: bool = False
    """Whether its views are drawn at random: an evaluation defaults to seeds 0 to 4 instead of 0."""
    privileged: bool = False
    """Whether it reads the ground truth (an oracle): it is given it at reset, and no other policy is."""

    def load(self) -> Any:
        """The object ``target`` names (importing its module)."""
        module, _, attribute = self.target.partition(":")
        return getattr(importlib.import_module(module), attribute)


_ENTRIES: dict[str, PolicyEntry] = {}


def register(entry: PolicyEntry) -> PolicyEntry:
    """Add ``entry`` to the registry; a name already taken is a ValueError."""
    if entry.name in _ENTRIES:
        raise ValueError(f"a policy named {entry.name!r} is registered already ({_ENTRIES[entry.name].target})")
    _ENTRIES[entry.name] = entry
    return entry


for _entry in (
    PolicyEntry("random", "planner", "nbvtai.policies.baselines:RandomPlanner",
                "a uniformly random pose in the action bounds", stochastic=True),
    PolicyEntry("random-hemisphere", "planner", "nbvtai.policies.baselines:RandomHemispherePlanner",
                "a random point on the hemisphere, looking at the centre", stochastic=True),
    PolicyEntry("uniform-hemisphere", "planner", "nbvtai.policies.baselines:UniformHemispherePlanner",
                "fixed hemisphere views flown ring by ring (5 heights x 6 azimuths)"),
    PolicyEntry("greedy-ig", "planner", "nbvtai.policies.baselines:GreedyInformationGainPlanner",
                "the candidate view that sees most unknown voxels of the occupancy grid"),
    PolicyEntry("oracle-greedy", "planner", "nbvtai.policies.baselines:OracleGreedyPlanner",
                "reads the ground truth: the candidate of largest true coverage gain", privileged=True),
    PolicyEntry("oracle-beam", "planner", "nbvtai.policies.baselines:OracleBeamPlanner",
                "reads the ground truth: the candidate order of largest AUC a beam search finds", privileged=True),
    PolicyEntry("uncertainty-nerf", "planner", "nbvtai.policies.radiance:UncertaintyGuidedPlanner",
                "the candidate a radiance field fitted per scene is least sure of (seconds per view)"),
    PolicyEntry("activermap", "planner", "nbvtai.policies.radiance:ActiveRMapPlanner",
                "uncertainty-nerf with ActiveRMap's travel term (seconds per view)"),
    PolicyEntry("gennbv", "network", "nbvtai.policies.gennbv:gennbv_extractor",
                "GenNBV's multi-source embedding of grid, grayscale views and pose history"),
    PolicyEntry("scan-rl", "network", "nbvtai.policies.scan_rl:scan_rl_extractor",
                "Scan-RL's encoder of the RGB history"),
):  # fmt: skip
    register(_entry)


def policy_names(kind: Literal["planner", "network"] | None = None) -> list[str]:
    """The registered names (of ``kind`` only, if given), in the order they were registered."""
    return [name for name, entry in _ENTRIES.items() if kind is None or entry.kind == kind]


def policy_entry(name: str, kind: Literal["planner", "network"] | None = None, key: str | None = None) -> PolicyEntry:
    """The entry of ``name``; a one-line ValueError lists the names of ``kind`` when there is none (after the
    config ``key`` that gave the name, if any)."""
    entry = _ENTRIES.get(name)
    if entry is None or (kind is not None and entry.kind != kind):
        where = f"{key}: " if key else ""
        what = "network" if kind == "network" else "policy"
        raise ValueError(f"{where}unknown {what} {name!r}; choose one of {', '.join(policy_names(kind))}")
    return entry


def make_planner(name: str, **options: Any) -> Planner:
    """The planner registered as ``name``, built with its keyword ``options`` (``beam_width=64``)."""
    entry = policy_entry(name, "planner")
    try:
        planner = entry.load()(**options)
    except TypeError as error:  # an option the planner does not take
        raise ValueError(f"policy {name!r}: {error}") from error
    if (planner.name, planner.stochastic, planner.privileged) != (entry.name, entry.stochastic, entry.privileged):
        raise ValueError(
            f"policy {name!r}: {entry.target} builds {planner.name!r} with stochastic={planner.stochastic}, "
            f"privileged={planner.privileged}; its entry says {entry.name!r}, {entry.stochastic}, {entry.privileged}"
        )
    return planner


def network_extractor(settings: PolicyConfig) -> tuple[type, dict[str, Any]]:
    """The SB3 features extractor's class and keywords of a run config's ``policy`` section (its ``network``)."""
    entry = policy_entry(settings.network, "network", key="policy.network")
    build: Callable[[PolicyConfig], tuple[type, dict[str, Any]]] = entry.load()
    return build(settings)


def planner_help() -> str:
    """The planners, one ``name: summary`` clause each, for the CLI's help."""
    return "; ".join(f"{entry.name}: {entry.summary}" for entry in _ENTRIES.values() if entry.kind == "planner")

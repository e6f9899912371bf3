"""benchmarks/raycast.py: --against loads another checkout's renderer, which renders what this one does."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from nbvtai.sim import Renderer, SceneBank

ROOT = Path(__file__).resolve().parent.parent


def _raycast_benchmark():
    spec = importlib.util.spec_from_file_location("raycast_benchmark", ROOT / "benchmarks" / "raycast.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bench = _raycast_benchmark()


def test_against_a_checkout_renders_with_its_own_renderer_class():
    against = bench._renderer_class_of(ROOT)  # this checkout, imported a second time under another name
    assert against is not Renderer and against.__module__ == "nbvtai_against_raycast"
    bank = SceneBank([bench.building_mesh()])
    poses = bench.ring_poses(3)[None]
    ids = np.zeros(1, np.int32)
    ours = Renderer(bank, width=24, height=24, gray_size=0).render(poses, ids)
    theirs = against(bank, width=24, height=24, gray_size=0).render(poses, ids)
    assert (ours["hit_kind"] == 2).any()
    for key in ("depth", "hit_kind", "triangle_id"):
        assert np.array_equal(ours[key], theirs[key]), key


def test_against_a_folder_without_a_renderer_names_the_missing_file(tmp_path):
    with pytest.raises(SystemExit, match=r"--against .*nbvtai/sim/raycast.py"):
        bench._renderer_class_of(tmp_path)


def test_functions_take_turns_in_rotating_order_and_each_gets_its_best_time():
    calls = []
    functions = {name: (lambda n=name: calls.append(n)) for name in "abc"}
    best = bench._best_of_in_turn(functions, repeats=4)
    assert "".join(calls) == "abc" + "bca" + "cab" + "abc"  # each round starts one further on: every slot in turn
    assert set(best) == set("abc") and all(np.isfinite(seconds) and seconds >= 0.0 for seconds in best.values())

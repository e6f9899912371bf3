import numpy as np
import pytest

from nbvtai.geometry import procedural
from nbvtai.geometry.mesh import clean, normalize
from nbvtai.geometry.procedural import FAMILIES, TEST_FAMILIES, TRAIN_FAMILIES, generate_building, house_specs


def test_procedural_train_and_test_families_do_not_overlap():
    assert set(TRAIN_FAMILIES).isdisjoint(TEST_FAMILIES)
    assert set(TRAIN_FAMILIES) | set(TEST_FAMILIES) == set(FAMILIES)
    assert len(FAMILIES) >= 6 and TEST_FAMILIES


def test_procedural_generator_is_deterministic_per_seed():
    spec = house_specs(1, seed=3, families=["villa"])[0]
    a, b = generate_building(spec), generate_building(spec)
    assert a.content_hash() == b.content_hash()
    assert house_specs(5, seed=3) == house_specs(5, seed=3)


def test_procedural_buildings_are_distinct():
    specs = house_specs(8, seed=0)
    hashes = {generate_building(s).content_hash() for s in specs}
    assert len(hashes) == len(specs)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_procedural_building_is_closed_and_outward_wound(family, back_face_hits):
    """Rays from outside never hit a back face: no holes, no inward faces, no exposed interior faces."""
    mesh = generate_building(house_specs(1, seed=1, families=[family])[0])
    assert 100 < mesh.num_triangles < 8000
    lo, hi = mesh.bounds()
    assert abs(lo[2]) < 1e-6 and abs(lo[0] + hi[0]) < 1e-4 and abs(lo[1] + hi[1]) < 1e-4
    assert set(np.unique(mesh.albedo).round(3)) and len(np.unique(mesh.albedo)) >= 3  # walls, roof, windows
    assert back_face_hits(mesh) < 1e-3


def test_procedural_normalised_building_fits_and_touches_the_box():
    mesh = normalize(clean(generate_building(house_specs(1, seed=2, families=["manor"])[0])))
    lo, hi = mesh.bounds()
    extent = hi - lo
    assert np.all(extent <= np.array([15.0, 15.0, 8.0]) + 1e-4)
    assert np.any(np.isclose(extent, [15.0, 15.0, 8.0], atol=1e-3))


def test_procedural_unknown_family_is_an_error():
    with pytest.raises(ValueError, match="unknown building famil"):
        house_specs(2, families=["igloo"])
    with pytest.raises(ValueError):
        generate_building(procedural.BuildingSpec("x", "igloo", 0))

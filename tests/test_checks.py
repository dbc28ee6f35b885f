"""One rule for the type of every value: numpy's real scalars are numbers, bools and strings
never are, and a flag is a bool."""

import numpy as np
import pytest

import hopperlab as hl


def test_numpy_scalars_are_numbers_everywhere():
    # route: the same hopper built from Python floats
    ref = hl.preset("kangaroo", k=10.0, D=0.5)
    m = hl.preset("kangaroo", k=np.float32(10), D=np.float32(0.5))
    assert m.k == ref.k and m.legs == ref.legs
    assert hl.Model(legs=ref.legs, k=np.int64(10), stance_gravity=np.True_).stance_gravity is True
    P = hl.StrideMap(hl.preset("slip3d"), rtol=np.float64(1e-12))
    assert np.array_equal(P([np.float64(0.0), np.float64(0.17)]), P([0.0, 0.17]))
    assert np.array_equal(P(np.array([0, 1], dtype=np.int64) * 0.17), P([0.0, 0.17]))


@pytest.mark.parametrize("call", [
    lambda: hl.preset("slip3d", beta1=np.bool_(True)),
    lambda: hl.preset("slip3d", k="10"),
    lambda: hl.Model(legs=(hl.Leg((0.0, 0.0, 0.0), 1.0),), stance_gravity="yes"),
    lambda: hl.find_gaits(hl.preset("slip3d"), askew="no"),
    lambda: hl.StrideMap(hl.preset("slip3d"))(["0.0", "0.17"]),
    lambda: hl.StrideMap(hl.preset("slip3d"), rtol=True),
    lambda: hl.stride_batch(hl.preset("slip3d"), [[0.0, 0.17]], params={"k": ["10"]}),
    lambda: hl.stride_batch(hl.preset("slip3d"), [[False, True]]),
    lambda: hl.follow("slip3d", "k", "9", 10.0),
    lambda: hl.follow("slip3d", "k", True, 10.0),
    lambda: hl.atlas("slip3d", {"k": ["8", "9"]}),
    lambda: hl.atlas("slip3d", {"k": [True, 9.0]}),
    lambda: hl.find_gait(hl.preset("slip3d"), delta2="0.17"),
])
def test_bools_and_strings_are_refused_with_one_clear_error(call):
    with pytest.raises(ValueError, match="number|True or False"):
        call()


def test_a_model_file_with_a_rising_design_touchdown_names_the_file_and_field(tmp_path):
    f = tmp_path / "up.toml"
    f.write_text('name = "up"\nk = 10.0\ng = 0.4\nbeta2 = 1.2566370614359172\n'
                 'design_delta2 = -1.0\n[[legs]]\nfoot = [0.0, 0.0, 0.0]\nstiffness = 1.0\n')
    with pytest.raises(ValueError, match=r"up.toml: Model.design_delta2 = -1.0 is out of range"):
        hl.load_model(f)


@pytest.mark.parametrize("spec, fixed", [("kangaroo", {"k": 12.0}), ("roach", {}),
                                         ("roach.toml", {})])
def test_families_survive_a_pickle_round_trip(spec, fixed):
    import pickle
    from pathlib import Path
    if spec.endswith(".toml"):
        spec = str(Path(__file__).parents[1] / "examples" / "models" / spec)
    f = hl.family(spec, **fixed)
    g = pickle.loads(pickle.dumps(f))
    # route: the hopper each builds at the same values, compared field by field
    assert g.parameters == f.parameters and g.defaults == f.defaults
    assert g.model() == f.model()

"""Every public function that takes a hopper takes it as a Model, a preset's name, a model
file or a Family, with the same answer (route: the function given hl.preset's or
hl.load_model's Model)."""

import numpy as np
import pytest

import hopperlab as hl


def test_a_name_a_file_and_a_family_are_the_model(tmp_path):
    m = hl.preset("kangaroo")
    path = tmp_path / "kangaroo.toml"
    path.write_text(hl.model_toml(m))
    ref = hl.find_gait(m, branch="upper")
    for spec in ("kangaroo", str(path), path, hl.family("kangaroo")):
        g = hl.find_gait(spec, branch="upper")
        assert np.array_equal(g.x, ref.x) and g.model == m
    assert [g.branch for g in hl.find_gaits("kangaroo")] == [g.branch for g in hl.find_gaits(m)]
    X = [[0.0, 0.2], [0.0, 0.3]]
    assert np.array_equal(hl.stride_batch("kangaroo", X).x_next, hl.stride_batch(m, X).x_next)
    assert np.array_equal(hl.gait_batch(str(path), X).x, hl.gait_batch(m, X).x)
    assert np.array_equal(hl.simulate("kangaroo", ref.x, 2).position,
                          hl.simulate(m, ref.x, 2).position)


@pytest.mark.parametrize("spec, fragment", [(3, "must be a Model, a preset name"),
                                            ("kangoo", "unknown model 'kangoo'"),
                                            (None, "must be a Model, a preset name")])
def test_anything_else_is_one_clear_error(spec, fragment):
    with pytest.raises(ValueError, match=fragment):
        hl.find_gait(spec)

"""Models are validated, immutable data; errors name the field, the value and the range."""

import dataclasses
import math

import numpy as np
import pytest

import hopperlab as hl


@pytest.mark.parametrize("field,value,words", [
    ("k", 0.0, "Model.k = 0.0"), ("k", -3, "stiffness in (0, 1e+06]"), ("k", math.nan, "Model.k = nan"),
    ("k", 2e6, "stiffness in (0, 1e+06]"), ("g", -0.1, "Model.g = -0.1"),
    ("g", 1e300, "gravity in [0, 1000]"), ("beta2", 1.6, "(0, π/2)"), ("beta2", 0.0, "Model.beta2"),
    ("beta1", 2.0, "Model.beta1"), ("kappa_h", -1.0, "Model.kappa_h"), ("k", "x", "not a number"),
    ("liftoff", "last", "Model.liftoff"),
])
def test_out_of_range_fields_are_named(field, value, words):
    with pytest.raises(ValueError) as e:
        hl.preset("slip3d").with_(**{field: value})
    assert words in str(e.value)


def test_leg_validation():
    with pytest.raises(ValueError, match="Leg.stiffness"):
        hl.Leg(stiffness=0.0)
    with pytest.raises(ValueError, match=r"Leg.foot\[2\]"):
        hl.Leg(foot=(0.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="3 components"):
        hl.Leg(foot=(0.0, 0.0))
    with pytest.raises(ValueError, match="at least one leg"):
        hl.Model(legs=())
    with pytest.raises(ValueError, match="rest length reaches"):
        hl.Prescribed((0.5, 1.0), 1.0)
    with pytest.raises(ValueError, match="Prescribed.duration"):
        hl.Prescribed((1.0,), -1.0)


def test_models_are_immutable_and_presets_overridable():
    m = hl.preset("kangaroo", k=12.0, D=0.3)
    assert m.k == 12.0 and m.legs[0].foot == (0.3, 0.0, 0.0)
    assert m.k * sum(leg.stiffness for leg in m.legs) == pytest.approx(1.15 * 12.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.k = 3.0
    assert hl.preset("rhex").kappa_h == 10.0 and hl.preset("rhex", kappa_h=2.0).kappa_h == 2.0
    with pytest.raises(ValueError, match="unknown model"):
        hl.preset("spider")
    with pytest.raises(ValueError, match="preset 'slip3d'"):
        hl.preset("slip3d", D=0.2)


def test_model_properties():
    assert hl.preset("kangaroo").mirror_symmetric and hl.preset("rhex").mirror_symmetric
    assert not hl.preset("slip3d", beta1=0.1).mirror_symmetric
    assert hl.preset("slip3d").conservative
    assert not hl.Model(legs=(hl.Leg((0.3, 0.0, 0.0)),)).mirror_symmetric


def test_prescribed_fit_interpolates_a_smooth_law():
    import numpy as np
    law = hl.Prescribed.fit(lambda t: 1 + 0.1 * np.sin(3 * t), 2.0)
    t = np.linspace(0, 2, 50)
    assert np.max(np.abs(law(t) - (1 + 0.1 * np.sin(3 * t)))) < 1e-11
    assert law(5.0) == pytest.approx(law(2.0))  # keeps its last value after the duration


def test_the_chebyshev_fit_is_numpys_interpolant():
    """The rest-length laws' fit (a discrete cosine transform of the samples) against numpy's
    chebinterpolate (the Vandermonde route) at the same degree, and the function itself."""
    from numpy.polynomial import chebyshev

    from hopperlab.model.model import chebyshev_fit

    T = 1.7
    fs = (lambda t: np.exp(np.sin(3 * t)), lambda t: 1 / (2 + t))

    def both(t):
        return np.column_stack([f(t) for f in fs])

    exact = chebyshev_fit(both, T, tol=0.0, max_degree=32)  # degree 32, nothing cut
    fitted = chebyshev_fit(both, T)
    for j, f in enumerate(fs):
        ref = chebyshev.chebinterpolate(lambda s: f(0.5 * T * (s + 1)), 32)
        assert np.max(np.abs(exact[:, j] - ref)) <= 1e-14
        t = np.linspace(0, T, 101)
        assert np.max(np.abs(chebyshev.chebval(2 * t / T - 1, fitted[:, j]) - f(t))) <= 1e-11

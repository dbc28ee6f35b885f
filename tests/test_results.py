"""Every result object has a short one-line repr and a JSON-ready to_dict() (a format check:
the values are the object's own, read back through JSON)."""

import json
import math

import numpy as np
import pytest

import hopperlab as hl


@pytest.fixture(scope="module")
def results():
    g = hl.find_gait("kangaroo", branch="upper")
    br = hl.follow("slip3d", "k", 9.0, 16.0)
    bd = hl.boundary("slip3d", "flip", "k", "beta2", (1.2, 1.3))
    sim = hl.simulate("slip3d", [0.0, 0.17], 2)
    resp = hl.perturbation_response(g, [0.0, 0.01], strides=4, tail=2)
    basin = hl.basin(g, [0.0, 0.01], [g.delta2], max_strides=3)
    batch = hl.gait_batch("slip3d", [[0.0, 0.17], [0.0, 0.5]])
    return [g, g.stability[0], g.stride, g.stride.pieces[0], br, br.special[0], bd,
            bd.special[0] if bd.special else bd, sim, sim.events[0], resp, basin, batch]


def test_each_repr_is_one_short_line(results):
    for r in results:
        text = repr(r)
        assert text.startswith(type(r).__name__ + "(") and "\n" not in text and len(text) < 300


def test_each_to_dict_is_json_and_holds_the_fields(results):
    for r in results:
        d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
        assert list(d) == [f for f in r.__dataclass_fields__]  # every field by name
        for name, value in d.items():
            mine = getattr(r, name)
            if isinstance(mine, np.ndarray) and mine.dtype.kind == "f" and mine.size:
                back = np.array([np.nan if v is None else v for v in np.ravel(value)], float)
                assert np.array_equal(back, mine.ravel(), equal_nan=True), name
            elif isinstance(mine, float) and math.isfinite(mine):
                assert value == mine, name

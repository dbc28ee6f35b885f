"""Code a user writes against hopperlab's public names, annotated: tests/test_types.py runs
mypy on it beside the package, so that the hints hopperlab ships (py.typed) are ones a type
checker accepts in use. It is checked, never run."""

from pathlib import Path

import numpy as np

import hopperlab as hl

model: hl.Model = hl.preset("kangaroo", k=10.0)
also: hl.Model = hl.load_model(Path("kangaroo.toml"))
text: str = hl.model_toml(model)
gait: hl.Gait = hl.find_gait(model, branch="lower")
named: hl.Gait = hl.find_gait("slip3d", branch="upper", delta2=0.2)
every: tuple[hl.Gait, ...] = hl.find_gaits("rhex")
radius: float = gait.spectral_radius
stable: bool = gait.stable
x: np.ndarray = gait.x
branch: hl.Branch = hl.follow(model, "k", 8.0, 12.0, branch="lower")
specials: tuple[hl.SpecialPoint, ...] = branch.special
sim: hl.Simulation = hl.simulate(model, gait.x, 5)
batch: hl.BatchResult = hl.stride_batch("kangaroo", np.zeros((4, 2)))
fam: hl.Family = hl.family("kangaroo")
physical: hl.Model = hl.physical_model("slip3d", mass="80 kg", leg_length="1 m",
                                       stiffness="20 kN/m", touchdown_speed="5 m/s")
best: hl.Design = hl.design("kangaroo", {"beta2": (1.1, 1.4)})
where: Path = hl.explore("atlas")
stored = hl.open_atlas("atlas")  # an xarray Dataset
hl.serve("atlas", port=8000, ready=print)

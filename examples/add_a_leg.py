"""Start from the kangaroo, add a third leg in front, and see what it does to stability.

    python examples/add_a_leg.py
"""

import hopperlab as hl

kangaroo = hl.preset("kangaroo", k=10)
# keep the total stiffness 1.15 k: the two side legs give 0.15 k to a leg planted ahead
sides = tuple(hl.Leg(leg.foot, 0.5, leg.rest_length) for leg in kangaroo.legs)
front = hl.Leg(foot=(0.0, 0.15, 0.0), stiffness=0.15)
three = kangaroo.with_(legs=sides + (front,), name="kangaroo+front")

start = hl.find_gait(kangaroo, branch="lower")
for model in (kangaroo, three):
    gait = hl.find_gait(model, delta2=start.delta2)
    verdict = "stable" if gait.stable else "unstable"
    print(f"{model.name:<15} legs {len(model.legs)}  delta2 = {gait.delta2:.6f}  "
          f"in-plane {gait.in_plane[0].real:+.6f}  out-of-plane {gait.out_of_plane.real:+.6f}  "
          f"pieces {len(gait.stability)}  -> {verdict}")
print()
print(hl.model_toml(three))

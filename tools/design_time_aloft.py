"""Time-aloft design of the coarse quad (docs/aim_and_design.md): python tools/design_time_aloft.py."""

import json
import time

import jax

jax.config.update("jax_enable_x64", True)
import jaxboom as jb  # noqa: E402

case = jb.load_case("quad", n_elements=4, inflow_iterations=4)
t0 = time.time()
res = jb.design(
    case,
    objective="time_aloft",
    free=("pitch", "coning", "speed", "layover", "elevation"),
    steps=30,
    learning_rate=0.03,
    min_height=0.8,
    progress=True,
)
wall = time.time() - t0
print("wall", wall)
print(res.message)
print(res.values)
print(res.start)
for lab, m in (("start", res.metrics_start), ("designed", res.metrics)):
    print(lab, {k: round(float(getattr(m, k)[0]), 3) for k in m._fields})
json.dump(
    dict(
        values=res.values,
        start=res.start,
        wall=wall,
        metrics={
            lab: {k: float(getattr(m, k)[0]) for k in m._fields}
            for lab, m in (("start", res.metrics_start), ("designed", res.metrics))
        },
    ),
    open("docs/design_time_aloft.json", "w"),
    indent=1,
)

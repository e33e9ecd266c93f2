"""The Python API in a few lines: one run, its metrics, and an ideal device as a bound.

Run: ``.venv/bin/python examples/notebook_api.py`` (tests/test_api.py runs it too).
"""

import railmr_mj as rm

# The paper's semiactive controller on an FRA class 6 track at the paper level, 5 s.
spec = rm.RunSpec(mode="semiactive-comfort", track="fra6", duration=5.0, seed=1)
res = rm.simulate(spec)
units = rm.metric_units()
for name, value in res.metrics(t_start=spec.t_start).items():
    print(f"{name:<18} {value:11.4e} {units[name]}")

# The same desired forces through an ideal semiactive damper (a bound: no 0 V floor).
bound = rm.simulate(rm.RunSpec(mode="semiactive-comfort", track="fra6", duration=5.0, seed=1,
                               device="ideal-semiactive"))
print("vertical RMS, MR damper / ideal semiactive:",
      f"{res.rms(spec.t_start)['vertical']:.4e} / {bound.rms(spec.t_start)['vertical']:.4e} m/s²")
print("replay:", " ".join(spec.command()))

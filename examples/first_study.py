# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A first study: does skyhook beat a well-chosen passive damper?
#
# The newcomer's study with railmr: skyhook control of the MR dampers against the same dampers
# held at 12 V (Passive On) and against the best viscous damper for this track and speed
# (`passive-best`), at 160 km/h on an FRA class 5 track, at two roughnesses: three times the
# paper's smooth level (`paper×3`) and the class's own amplitude (level 1, the default of a
# study). Seeds 1–3, 20 s per run, analytic engine: the defaults (docs/defaults.md).
#
# This file is a [jupytext](https://jupytext.readthedocs.io) percent script: open it as a
# notebook with jupytext, or run it as it is, `.venv/bin/python examples/first_study.py` (about
# 1–3 minutes; a second run reuses the finished runs). The README's three-command tour runs the
# same study on the command line and gives the same numbers (tests/test_tutorial.py checks it).

# %%
import json
import os
from pathlib import Path

import pandas as pd

import railmr_mj as rm
from railmr_mj import numba_cache

numba_cache.configure()  # before a module with kernels is imported directly (railmr_mj/numba_cache.py)

from railmr_mj.analysis.comfort import sperling_band  # noqa: E402

pd.set_option("display.width", 120)

# %% tags=["parameters"]
# The study's parameters. The environment variables let a test run it short; the numbers
# quoted below are of the full run (20 s, seeds 1-3).
DURATION = float(os.environ.get("RAILMR_TUTORIAL_DURATION", "20"))  # s per run
SEEDS = os.environ.get("RAILMR_TUTORIAL_SEEDS", "1-3")  # evaluation seeds (railmr's --seeds spelling)
WORKERS = int(os.environ["RAILMR_TUTORIAL_WORKERS"]) if "RAILMR_TUTORIAL_WORKERS" in os.environ else None
SPEED_KMH = 160.0
TRACK = "fra5"
# Each level's output folder: the folders the README's tour writes.
LEVELS = {"paper×3": "first-study-paper3", "1": "first-study-1"}

# %% [markdown]
# ## The benchmark at each level
#
# `rm.compare` is `railmr compare`: it adds Passive On and `passive-best` to the controllers
# asked for, finds the best viscous csz for each track, level and speed on held-out seeds
# (101–102), runs every row on the evaluation seeds, and returns one row per run as a DataFrame
# (`rm.load_results(folder)` reads it back later). A finished run is not run again.

# %%
runs = {}
for level, folder in LEVELS.items():
    runs[level] = rm.compare("skyhook", folder, speed_kmh=[SPEED_KMH], tracks=[TRACK], levels=[level],
                             seeds=SEEDS, duration=DURATION, engine="analytic", workers=WORKERS,
                             progress=True)
df = pd.concat(runs.values(), ignore_index=True)
print(df[["level_label", "mode", "seed", "comfort_car_wb_rms", "comfort_car_sperling_wz"]].to_string())

# %% [markdown]
# The best passive damper of each level (its csz, found on seeds 101–102). The paper's Passive
# has csz = 80 kN·s/m; the MR damper at 0 V gives about 28 kN·s/m.

# %%
for level, folder in LEVELS.items():
    (best,) = json.loads((Path(folder) / "compare.json").read_text(encoding="utf-8"))["passive_best"]
    print(f"level {level}: best passive csz = {best['csz'] / 1e3:.1f} kN·s/m")

# %% [markdown]
# ## The tidy table
#
# Car-body Wb-weighted RMS acceleration (ISO 2631 / EN 12299) and Sperling's Wz, mean and
# spread over the seeds, per level and mode. The rows of the best passive damper are labelled
# `passive-best`, so grouping by mode never mixes them with another passive row.

# %%
table = (df.groupby(["level_label", "mode"], sort=False)
         .agg(wb_rms_mean=("comfort_car_wb_rms", "mean"), wb_rms_std=("comfort_car_wb_rms", "std"),
              sperling_wz=("comfort_car_sperling_wz", "mean"), seeds=("seed", "nunique")))
table[["wb_rms_mean", "wb_rms_std"]] *= 1e3  # m/s² → 10⁻³ m/s², the benchmark's unit
table["sperling_band"] = table["sperling_wz"].map(sperling_band)
print(f"car-body Wb RMS in 10⁻³ {df.attrs['units']['comfort_car_wb_rms']}, {DURATION:g} s per run, seeds {SEEDS}")
print(table.to_string(float_format=lambda x: f"{x:.4g}"))

# %% [markdown]
# ## Skyhook against the references
#
# The change of the mean car-body Wb RMS, in per cent, and in how many seeds skyhook is the
# lower one (the seeds pair the rows: each seed is the same track under every mode).

# %%
wb = df.pivot_table(index=["level_label", "seed"], columns="mode", values="comfort_car_wb_rms")
means = wb.groupby(level="level_label", sort=False).mean()
verdict = pd.DataFrame({
    "vs passive-best (%)": 100.0 * (means["skyhook"] / means["passive-best"] - 1.0),
    "vs passive-on (%)": 100.0 * (means["skyhook"] / means["passive-on"] - 1.0),
    "seeds lower than passive-best": (wb["skyhook"] < wb["passive-best"]).groupby(level="level_label", sort=False).sum(),
    "seeds": wb.groupby(level="level_label", sort=False).size(),
}).loc[df["level_label"].unique()]  # the levels in the study's order
print(verdict.to_string(float_format=lambda x: f"{x:+.1f}"))

# %% [markdown]
# ## What it shows
#
# The full run (20 s, seeds 1–3, analytic engine; measured 2026-12-21, 45 s wall on a shared
# 2-core machine). Car-body Wb RMS in 10⁻³ m/s², mean ± std over the seeds; the best passive
# csz is 16.5 kN·s/m at both levels (the passive vehicle is linear, so its best damper does not
# depend on the level):
#
# | level | skyhook | Passive On | best passive | skyhook vs best passive | vs Passive On | Sperling Wz |
# |---|---|---|---|---|---|---|
# | paper×3 (= 0.04598) | 6.348 ± 0.272 | 6.642 ± 0.306 | 6.281 ± 0.235 | +1.1 % (lower in 1 of 3 seeds) | −4.4 % | 0.99–1.01, (below) just noticeable |
# | 1 (= paper×65.24) | 128.6 ± 6.7 | 142.3 ± 5.4 | 136.6 ± 5.1 | **−5.8 %** (lower in 3 of 3) | −9.6 % | 2.44–2.54, clearly noticeable to more pronounced |
#
# **The conclusion depends on the roughness.** At three times the paper level the ride is at
# Sperling's "just noticeable" threshold, and skyhook beats only the MR dampers held at 12 V: it
# is 1.1 % *above* the best viscous damper, lower in one seed of three. A study at that level
# would conclude that semiactive control buys nothing over a well-chosen damper. At the track
# class's own amplitude (level 1, 21.7 times rougher, a ride "clearly noticeable" to "more
# pronounced") skyhook is 5.8 % below the best passive damper in every seed. The reason is the
# small MR damper: its 0 V force floor (about 28 kN·s/m) is above the best csz, so at small
# deflection rates it cannot be as soft as the best damper, and its controllable range only
# pays on a rough track. Before concluding, sweep the level (`levels=["paper×3", "1"]`, or
# `--levels` on the command line). docs/benchmarks.md has the same study with the comfort LQG
# and at the paper level itself.

# %% [markdown]
# ## Next
#
# The same study on the command line: the README's three-command tour. More laws
# (`semiactive-comfort`, `clipped-optimal`, …), speeds and levels: `rm.compare` takes lists
# (docs/benchmarks.md runs them); a grid of plain runs: `rm.sweep`; one run's time series:
# `rm.simulate(rm.RunSpec(...))` (docs/tutorial.md).

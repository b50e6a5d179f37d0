# %% [markdown]
# # hfsweep from Python: a sweep built in code, run, and drawn
#
# The package runs the same engine as the `hfsweep` command line and hands
# its tables over as Arrow, so pyarrow, polars, pandas and duckdb read them
# as they are. Install it from a checkout with `pip install ./python`.
#
# This notebook is the twin of `examples/quickstart.py` (the tests run it
# and check the two agree; `scripts/quickstart-notebook` writes the notebook).

# %% [markdown]
# A sweep is a dict of the sweep file's structure: the paper's three
# feedback factors at two levels each, and a control group without feedback.
# 16 trials a cell of 1500 steps take a few seconds on a laptop's CPU.
# `out=None` keeps the results in a private temporary directory; give a path
# to keep them where `hfsweep summarize` and the rest of the command line
# read them. 1500 steps are too few to beat an arm held still at the
# task's centre (0.382 rad, what a trial must beat by default to count as
# learned), so `fail_above` fails only a trial worse than an arm pinned at a
# joint limit, or collapsed there. This cell needs nothing but the package.

# %%
import hfsweep

sweep = hfsweep.Sweep({
    "name": "quickstart",
    "seed": 1,
    "steps": 1500,
    "bin_steps": 100,
    "fail_above": 0.76,
    "group": [
        {"name": "feedback", "replicates": 16,
         "p_feedback": [0.05, 0.5], "p_correct": [0.6, 0.9], "smear": [0.2, 0.9]},
        {"name": "control", "replicates": 16, "p_feedback": 0.0},
    ],
})
res = hfsweep.run(sweep, backend="auto", progress=False)
print(sweep, res.run)

# %% [markdown]
# The tables cross to polars (or pyarrow, pandas, duckdb) without a copy;
# the figures below need `pip install polars matplotlib`.

# %%
import matplotlib.pyplot as plt
import polars as pl

trials = pl.DataFrame(res.trials())
curves = pl.DataFrame(res.curves())

# %% [markdown]
# Learning curves: the mean tracking error in each bin of steps, one line
# per level of P(feedback), the control its own line.

# %%
per_bin = (
    curves.join(trials.select("trial_id", "group", "p_feedback"), on="trial_id")
    .with_columns(pl.when(pl.col("group") == "control").then(pl.lit("control"))
                  .otherwise(pl.format("P(feedback) = {}", pl.col("p_feedback"))).alias("line"))
    .group_by("line", "step_end").agg(pl.col("tracking_error").mean())
    .sort("line", "step_end")
)
fig, ax = plt.subplots(figsize=(6, 3.5))
for (line,), part in per_bin.group_by("line", maintain_order=True):
    ax.plot(part["step_end"], part["tracking_error"], label=line)
ax.set(xlabel="step", ylabel="mean tracking error (rad)", title="Learning curves")
ax.legend()

# %% [markdown]
# Figure 2 of the paper: the final error at each level of each feedback
# factor, pooling the others, against the control's mean (the band).

# %%
control = pl.DataFrame(res.summarize()).filter(pl.col("group") == "control")
fig, axes = plt.subplots(1, 3, figsize=(9, 3), sharey=True)
for ax, key in zip(axes, ["p_feedback", "p_correct", "smear"]):
    level = pl.DataFrame(res.summarize(by=key))
    ax.errorbar(level[key], level["mean_final_error"], yerr=level["sem"], fmt="o-")
    mean, sem = control["mean_final_error"][0], control["sem"][0]
    ax.axhspan(mean - sem, mean + sem, alpha=0.3, label="control")
    ax.set(xlabel=key)
axes[0].set(ylabel="final error (rad)")
axes[0].legend()
fig.tight_layout()

# %% [markdown]
# The paper's claims, judged on these trials: with so few, most are not
# reproduced; `hfsweep claims` prints the same table.

# %%
pl.DataFrame(res.claims()).select("claim", "holds", "verdict")

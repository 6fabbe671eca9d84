# %% [markdown]
# # The testbed from Python
#
# A notebook-style tour (cells marked `# %%`, runnable as a script or cell by cell in an
# editor that knows the markers): the testbed's modes, the quintic of thesis eq. 4.1, a short
# optimisation with a progress callback, the optimised motion against the quintic, and the
# Coupling Map. Figures go to `--out` (default `out/python-tour`) as PNG files.
#
#     pip install ./python matplotlib
#     python python/examples/testbed_tour.py [--out DIR] [--quick]
#
# `--quick` (as the tests run it) optimises 15 knots for a few iterations; without it the task's
# full optimisation runs (about 8 s in a release build).

# %%
import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files, not windows: the script also runs headless
import matplotlib.pyplot as plt
import numpy as np

import flex

ROOT = Path(__file__).resolve().parents[2]
parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--out", type=Path, default=ROOT / "out" / "python-tour")
parser.add_argument("--quick", action="store_true", help="a few iterations at 15 knots")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## The model and its modes
# The joints locked, gravity's linearised stiffness included.

# %%
task = flex.load_task(ROOT / "tasks" / "testbed-task1.toml")
modes = flex.modes(task)
print(task, "\nfrequencies (Hz):", np.round(modes.frequencies_hz, 4))

# %% [markdown]
# ## The quintic (thesis eq. 4.1)

# %%
quintic = flex.simulate(task)
print(f"quintic: J = {quintic.costs.total:.6e} (strain {quintic.costs.strain:.3e})")

# %% [markdown]
# ## Optimising with a progress callback
# The callback gets a dict per iteration; returning False would stop the run (Ctrl-C too).

# %%
history = []


def progress(event):
    history.append((event["total_iterations"], event["value"]))
    if event["iteration"] % 10 == 0:
        print(f"  level {event['level'] + 1}/{event['levels']} start {event['start'] + 1}"
              f"/{event['starts']} iteration {event['iteration']}: J = {event['value']:.6e}")


options = {"knots": 15, "max_iters": 3, "init": "polynomial"} if args.quick else {}
started = time.perf_counter()
result = flex.optimize(task, callback=progress, **options)
print(f"optimised: J = {result.costs.total:.6e} in {time.perf_counter() - started:.1f} s, "
      f"{result.iterations} iterations, start {result.chosen_start}, stop {result.stop}")
optimal = flex.simulate_result(task, result)

# %%
fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
for sim, label in [(quintic, "quintic"), (optimal, "optimised")]:
    for k, joint in enumerate(task.joints):
        axes[0].plot(sim.t, np.degrees(sim.columns[f"q_{joint}"]), label=f"{joint}, {label}")
    axes[1].plot(sim.t, sim.u[:, 1], label=f"elbow, {label}")
    axes[2].semilogy(sim.t, np.maximum(sim.strain_energy, 1e-12), label=label)
axes[0].set_ylabel("joint angle (°)")
axes[1].set_ylabel("elbow acceleration (rad/s²)")
axes[2].set_ylabel("strain energy (J)")
axes[2].set_xlabel("t (s)")
for ax in axes:
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(args.out / "trajectories.png", dpi=100)

# %%
its, values = zip(*history)
plt.figure(figsize=(6, 3.5))
plt.semilogy(its, values, ".", markersize=3)
plt.xlabel("iteration (all starts)")
plt.ylabel("J")
plt.title("optimiser progress")
plt.tight_layout()
plt.savefig(args.out / "progress.png", dpi=100)

# %% [markdown]
# ## The Coupling Map (thesis §3.3) with both paths

# %%
cmap = flex.coupling_map(task, grid=41 if args.quick else 101)
plt.figure(figsize=(6, 5))
plt.pcolormesh(np.degrees(cmap.q1), np.degrees(cmap.q2), cmap.lambda_max.T, shading="auto")
plt.colorbar(label="λ_max")
for sim, label in [(quintic, "quintic"), (optimal, "optimised")]:
    plt.plot(np.degrees(sim.columns["q_shoulder"]), np.degrees(sim.columns["q_elbow"]), label=label)
plt.xlabel("shoulder (°)")
plt.ylabel("elbow (°)")
plt.legend()
plt.tight_layout()
plt.savefig(args.out / "coupling_map.png", dpi=100)
print("wrote", *sorted(p.name for p in args.out.glob("*.png")))

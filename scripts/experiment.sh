#!/usr/bin/env bash
# Thesis chapter 4 on the emulated testbed, end to end:
#   1. vibration tests (pluck, strike, slap) on plants/testbed.toml and identification of the
#      virtual hinge's stiffness (§4.2.3);
#   2. for testbed-task1 and testbed-task2, the three trajectories of §4.3.2 — Polynomial,
#      Constrained and Optimal — optimised and simulated on the planning model by `flex compare`,
#      then each run on the emulated plant (flex run-experiment);
#   3. tables 4.4–4.8 side by side with the thesis's numbers, in docs/experiment-results.md.
#
# Usage: [KNOTS=31] [MAX_ITERS=300] scripts/experiment.sh [OUT_DIR]
#        (default OUT_DIR: $CARGO_TARGET_DIR/experiment, outside the tree). Needs python3.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET=${CARGO_TARGET_DIR:-target}
OUT=${1:-$TARGET/experiment}
cargo build --release -p flex
FLEX="$TARGET/release/flex"
PLANT=plants/testbed.toml
mkdir -p "$OUT"

# 1. Vibration tests and identification.
for t in pluck strike slap; do
  "$FLEX" run-experiment --test "$t" --plant "$PLANT" --out "$OUT/vibration" --duration 20
done
"$FLEX" identify "$OUT"/vibration/{pluck,strike,slap}.csv --model models/testbed.toml \
  --out "$OUT/identify" --free hinge.stiffness
# The independent truth testbed's records (tests/reference/vibration): the hinge fitted, and
# the beam's EI fitted with the hinge left at the model's (wrong) value.
REF=tests/reference/vibration
for free in hinge.stiffness ei; do
  "$FLEX" identify "$REF"/{pluck,strike,slap}.csv --model models/testbed.toml \
    --out "$OUT/reference-identify/$free" --free "$free"
done

# 2. Trajectories: `flex compare` optimises Constrained and Optimal and simulates all three
#    on the planning model (tables 4.5/4.7); each is then run on the emulated plant.
#    KNOTS and MAX_ITERS (environment) shorten the optimisations; default: the tasks' own.
for task in testbed-task1 testbed-task2; do
  base="$OUT/$task"
  "$FLEX" compare "tasks/$task.toml" --out "$base/model" ${KNOTS:+--knots "$KNOTS"} \
    ${MAX_ITERS:+--max-iters "$MAX_ITERS"}
  for kind in polynomial constrained optimal; do
    "$FLEX" run-experiment "tasks/$task.toml" --trajectory "$base/model/$kind/trajectory.csv" \
      --plant "$PLANT" --out "$base/$kind/experiment"
  done
done

# 3. Tables.
python3 - "$OUT" <<'PY'
import json, os, sys
out = sys.argv[1]
kinds = ["polynomial", "constrained", "optimal"]
names = {"polynomial": "Polynomial", "constrained": "Constrained", "optimal": "Optimal"}
# Thesis tables 4.4-4.8 (Pond 1999).
t44 = {"testbed-task1": {"polynomial": [0.2885, 0.2690, 0.1107, 0.1100],
                         "constrained": [0.2345, 0.2150, 0.0778, 0.0820],
                         "optimal": [0.7805, 1.0678, 0.2844, 0.4546]},
       "testbed-task2": {"polynomial": [0.2890, 0.5940, 0.1086, 0.0908],
                         "constrained": [0.3965, 0.7040, 0.2009, 0.1414],
                         "optimal": [0.6983, 1.0230, 0.2734, 0.4428]}}
sim = {"testbed-task1": {"polynomial": [1.69e-4, 1.39e-3, 3.04e-12, 1.56e-3],
                         "constrained": [2.73e-5, 1.00e-3, 2.42e-12, 1.03e-3],
                         "optimal": [4.97e-8, 8.21e-6, 1.84e-10, 8.26e-6]},
       "testbed-task2": {"polynomial": [1.74e-9, 1.27e-3, 3.04e-12, 1.27e-3],
                         "constrained": [3.24e-6, 4.08e-4, 8.54e-12, 4.11e-4],
                         "optimal": [6.58e-8, 1.78e-6, 1.04e-10, 1.84e-6]}}
exp = {"testbed-task1": {"polynomial": [1.42e-4, 3.21e-3, 1.29e-9, 3.35e-3],
                         "constrained": [7.73e-4, 2.51e-3, 9.18e-10, 3.28e-3],
                         "optimal": [1.09e-3, 6.92e-4, 3.65e-8, 1.78e-3]},
       "testbed-task2": {"polynomial": [2.18e-4, 3.16e-3, 1.00e-9, 3.37e-3],
                         "constrained": [1.71e-3, 1.81e-3, 1.06e-9, 3.51e-3],
                         "optimal": [1.73e-3, 5.09e-4, 3.14e-8, 2.24e-3]}}
def load(task, kind, part):
    if part == "model":
        p = os.path.join(out, task, "model", "compare.json")
        if not os.path.exists(p):
            return None
        return next((t for t in json.load(open(p))["trajectories"] if t["name"].lower() == kind), None)
    p = os.path.join(out, task, kind, part, "summary.json")
    return json.load(open(p)) if os.path.exists(p) else None
def costs(s):
    c = s["cost"]
    return [c["final"], c["strain"], c["inputs"], c["total"]]
L = ["# Thesis chapter 4 on the emulated testbed", "",
     "Written by `scripts/experiment.sh` (plant `plants/testbed.toml`). Ours | thesis in each cell.",
     "The thesis's Inputs column is not comparable (see /work/shared/benchmarks.md); compare ratios, not digits.", ""]
idp = os.path.join(out, "identify", "summary.json")
if os.path.exists(idp):
    s = json.load(open(idp))
    L += ["## Identification (§4.2.3, table 4.2)", "",
          f"Measured first frequency {s['measured_frequencies_hz'][0]:.4f} Hz (thesis: 2.5 Hz), damping ratio {s['damping_ratio']:.4f} (thesis: < 1 %).",
          f"Model first frequency {s['model_frequencies_hz_before'][0]:.4f} → {s['model_frequencies_hz_after'][0]:.4f} Hz; "
          + ", ".join(f"{k} {v['before']} → {v['after']:.2f}" for k, v in s["parameters"].items()) + " (thesis: 672 N·m/rad).", ""]
truth_path = "tests/reference/vibration/truth.json"
ref = {f: os.path.join(out, "reference-identify", f, "summary.json") for f in ["hinge.stiffness", "ei"]}
if os.path.exists(truth_path) and all(os.path.exists(p) for p in ref.values()):
    truth = json.load(open(truth_path))
    tf = truth["frequencies_hz"]
    runs = {f: json.load(open(p)) for f, p in ref.items()}
    measured = runs["hinge.stiffness"]["measured_frequencies_hz"]
    truth_value = {"hinge.stiffness": truth["hinge_stiffness"], "ei": None}
    L += ["## Identification on independent records: a right and a mis-specified model", "",
          "Records of the independent truth testbed (`tests/reference/vibration/`: 4 beam elements, hinge "
          f"{truth['hinge_stiffness']:g} N·m/rad, ζ = {truth['damping_ratio']:g}, true frequencies "
          + ", ".join(f"{f:.4f}" for f in tf[:3]) + " Hz), identified with `models/testbed.toml` (1 element, hinge 672 N·m/rad). "
          "Measured frequencies " + ", ".join(f"{f:.4f}" for f in measured) + f" Hz, damping ratio {runs['hinge.stiffness']['damping_ratio']:.4f}.", "",
          "| fitted | before | after | bias | model f₁, f₂, f₃ (Hz) | f₂ against the measured f₂ |", "|---|---|---|---|---|---|"]
    for f, s in runs.items():
        (name, p), = s["parameters"].items()
        after = p["after"]
        # The truth's EI is the model's: the truth differs in its hinge, mesh and damping only.
        truth_v = truth_value[f] if truth_value[f] is not None else p["before"]
        fa = s["model_frequencies_hz_after"]
        label = f"`{name}`" + ("" if f == "hinge.stiffness" else " (hinge held at 672)")
        L.append(f"| {label} | {p['before']:.4g} | {after:.4g} | {100 * (after / truth_v - 1):+.3f} % | "
                 + ", ".join(f"{x:.3f}" for x in fa[:3]) + f" | {100 * (fa[1] / measured[1] - 1):+.2f} % |")
    L += ["", "Both fits match f₁ exactly, so f₁ alone cannot tell them apart. With the hinge wrong (10 % too stiff), "
          "the fit makes up for it with a softer beam: EI comes out biased low, and the model then misplaces the "
          "higher modes, a shift the measured second peak shows (the right model predicts it to about 0.1 %). A fitted parameter is only as good as the parameters held fixed; compare the predicted higher "
          "frequencies with the measured ones before trusting it.", ""]
L += ["## Table 4.4: maximum absolute tracking errors", "",
      "| Task | Trajectory | shoulder (deg) | elbow (deg) | shoulder (rad/s) | elbow (rad/s) |", "|---|---|---|---|---|---|"]
missing = []
for task in ["testbed-task1", "testbed-task2"]:
    for k in kinds:
        s = load(task, k, "experiment")
        th = t44[task][k]
        if s is None:
            missing.append(f"{task} {k}")
            L.append(f"| {task} | {names[k]} | – \\| {th[0]} | – \\| {th[1]} | – \\| {th[2]} | – \\| {th[3]} |")
            continue
        e = s["tracking_error"]["angle_deg"] + s["tracking_error"]["rate_rad_s"]
        L.append(f"| {task} | {names[k]} | " + " | ".join(f"{a:.4f} \\| {b}" for a, b in zip(e, th)) + " |")
for table, part, ref in [("4.5", "model", sim["testbed-task1"]), ("4.6", "experiment", exp["testbed-task1"]),
                         ("4.7", "model", sim["testbed-task2"]), ("4.8", "experiment", exp["testbed-task2"])]:
    task = "testbed-task1" if table in ("4.5", "4.6") else "testbed-task2"
    what = "simulated" if part == "model" else "experimental (emulated plant)"
    L += ["", f"## Table {table}: {task}, objective costs, {what}", "",
          "| Trajectory | Final | Strain | Inputs | Total |", "|---|---|---|---|---|"]
    for k in kinds:
        s = load(task, k, part)
        c = costs(s) if s else [None] * 4
        L.append(f"| {names[k]} | " + " | ".join(("–" if a is None else f"{a:.3g}") + f" \\| {b:.3g}" for a, b in zip(c, ref[k])) + " |")
    got = {k: load(task, k, part) for k in kinds}
    if part == "experiment" and all(got.values()):
        best = min(kinds, key=lambda k: got[k]["cost"]["strain"])
        L += ["", f"Lowest measured strain cost: **{names[best]}** (thesis: Optimal)."]
if missing:
    L += ["", "Missing (a failed step): " + ", ".join(missing) + "."]
knots = os.environ.get("KNOTS")
if knots:
    L += ["", f"Optimised with {knots} knots (KNOTS), not the tasks' own."]
os.makedirs("docs", exist_ok=True)
open("docs/experiment-results.md", "w").write("\n".join(L) + "\n")
print("wrote docs/experiment-results.md")
PY

"""The Python bindings against the command line and the independent reference.

Run from the repository root after `pip install ./python` (scripts/test.sh does both). The
comparisons with the command line need the `flex` binary: FLEX_BIN, else target/{debug,release}/flex.
"""

from __future__ import annotations

import _thread
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import flex

ROOT = Path(__file__).resolve().parents[2]
TASK1 = ROOT / "tasks" / "testbed-task1.toml"
TESTBED = ROOT / "models" / "testbed.toml"

# The quick optimisation both front ends run: the first level only (15 knots), 5 iterations
# per level, the default family of starts.
QUICK = {"knots": 15, "max_iters": 5}


def flex_bin() -> Path:
    given = os.environ.get("FLEX_BIN")
    if given:
        path = Path(given)
        assert path.is_file(), f"FLEX_BIN={given} is not a file"
        return path
    for profile in ("debug", "release"):
        path = ROOT / "target" / profile / "flex"
        if path.is_file():
            return path
    pytest.skip("no flex binary: set FLEX_BIN or build it (cargo build -p flex)")


def test_task_and_model_load_with_their_names_and_angles():
    task = flex.load_task(TASK1)
    assert task.name == "testbed-task1"
    assert task.joints == ["shoulder", "elbow"]
    assert task.knots > 0 and task.duration > 0
    assert isinstance(task.start, np.ndarray) and task.start.shape == (2,)
    assert task.model.name == "testbed"
    model = flex.load_model(TESTBED)
    assert model.flexible == ["elbow"]
    assert model.elastic == ["elbow_hinge", "elbow_w1", "elbow_theta1"]


def test_broken_files_and_options_raise_input_errors_naming_them():
    with pytest.raises(flex.InputError, match="no-such-task.toml"):
        flex.load_task(ROOT / "tasks" / "no-such-task.toml")
    broken = ROOT / "tests" / "broken" / "urdf" / "missing-parent.toml"
    with pytest.raises(flex.InputError, match=r'missing-parent.urdf:16: <joint name="elbow">'):
        flex.load_model(broken)
    task = flex.load_task(TASK1)
    with pytest.raises(flex.InputError, match="tol_window: need at least 1 iteration"):
        flex.optimize(task, tol_window=0)
    with pytest.raises(flex.InputError, match="init"):
        flex.optimize(task, init="nonsense")
    with pytest.raises((OverflowError, TypeError), match="polish_iters"):
        flex.optimize(task, polish_iters=-1)
    assert issubclass(flex.InputError, flex.FlexError)


def test_modes_match_the_command_line_and_the_urdf_testbed():
    out = subprocess.run(
        [flex_bin(), "modes", TESTBED, "--json"], cwd=ROOT, capture_output=True, check=True
    )
    cli = json.loads(out.stdout)["frequencies_hz"]
    m = flex.modes(TESTBED)
    assert m.frequencies_hz.shape == (3,)
    np.testing.assert_allclose(m.frequencies_hz, cli, rtol=1e-12)
    urdf = flex.modes(ROOT / "models" / "testbed-urdf.toml")
    np.testing.assert_allclose(urdf.frequencies_hz, m.frequencies_hz, rtol=1e-9)
    # The testbed's joints turn about the vertical, along its beam: its locked modes do not
    # depend on the angles; gravity's stiffness softens the first.
    assert flex.modes(TESTBED, gravity=False).frequencies_hz[0] > m.frequencies_hz[0]
    with pytest.raises(flex.InputError, match="at: .* has 2 joints"):
        flex.modes(TESTBED, at=[0.0])


def test_simulating_the_quintic_gives_the_references_strain():
    sim = flex.simulate(TASK1, samples=201)
    # The independent reference's Strain for this task (tests/reference/reference.json).
    assert abs(sim.costs.strain / 6.514590231851e-4 - 1.0) < 1e-6
    assert sim.t.shape == (201,) and sim.t[0] == 0.0
    # x = (q_r, q_e, q̇_r, q̇_e): 2 joints, a hinge and one beam element's 2 coordinates.
    assert sim.x.shape == (201, 10) and sim.u.shape == (201, 2)
    np.testing.assert_array_equal(sim.columns["q_elbow"], sim.x[:, 1])
    assert sim.energy_check_max_rel_error < 1e-5


def test_a_knot_file_and_the_same_knot_values_simulate_alike(tmp_path):
    task = flex.load_task(TASK1)
    times = (np.arange(task.knots) + 1) * task.duration / (task.knots + 1)
    values = np.column_stack([np.sin(2 * np.pi * times), 0.5 * np.cos(np.pi * times)])
    path = tmp_path / "knots.csv"
    rows = ["t," + ",".join(task.moving)]
    rows += [f"{t:.17g},{a:.17g},{b:.17g}" for t, (a, b) in zip(times, values)]
    path.write_text("\n".join(rows) + "\n")
    from_file = flex.simulate(task, path, samples=51)
    from_values = flex.simulate(task, knot_values=values, samples=51)
    assert from_file.costs == from_values.costs
    assert from_file.costs.total != flex.simulate(task, samples=51).costs.total


def test_optimize_gives_the_command_lines_J(tmp_path):
    out = tmp_path / "cli"
    subprocess.run(
        [
            flex_bin(),
            "optimize",
            TASK1,
            "--knots",
            str(QUICK["knots"]),
            "--max-iters",
            str(QUICK["max_iters"]),
            "--out",
            out,
        ],
        cwd=ROOT,
        capture_output=True,
        check=True,
    )
    summary = json.loads((out / "summary.json").read_text())
    costs = summary.get("costs", summary.get("cost"))
    events = []
    result = flex.optimize(TASK1, callback=events.append, **QUICK)
    assert abs(result.costs.total - costs["total"]) <= 1e-12 * abs(costs["total"])
    assert result.iterations == summary["iterations"]
    assert result.chosen_start == summary["chosen_start"]
    assert result.values.shape == (15, 2) and result.joint_values.shape == (15, 2)
    # Every start reports its first point too (iteration 0): the counter ends at the run's.
    assert max(e["total_iterations"] for e in events) == result.iterations
    assert len(events) > result.iterations
    assert all(e["event"] == "iteration" and e["x"].shape == (30,) for e in events)
    assert not result.interrupted
    # The result simulates to its own J.
    sim = flex.simulate_result(TASK1, result, samples=101)
    assert abs(sim.costs.total / result.costs.total - 1.0) < 1e-6


def test_a_callback_returning_false_stops_the_run():
    seen = []

    def stop_after_three(event):
        seen.append(event["total_iterations"])
        return len(seen) < 3

    result = flex.optimize(TASK1, knots=15, max_iters=50, init="polynomial", callback=stop_after_three)
    assert result.interrupted
    assert len(seen) == 3
    assert result.iterations <= 3


def test_an_exception_in_the_callback_stops_the_run_and_is_raised():
    def fail(event):
        raise ValueError("from the callback")

    with pytest.raises(ValueError, match="from the callback"):
        flex.optimize(TASK1, knots=15, max_iters=50, init="polynomial", callback=fail)


def test_ctrl_c_cancels_the_run_with_keyboard_interrupt(tmp_path):
    # Ctrl-C as the interpreter sees it: SIGINT's KeyboardInterrupt on the main thread, sent
    # (from the optimiser's thread, as a signal arrives from outside) once the run, which holds
    # no interpreter lock, has reported its second iteration. Not after a fixed time: on a
    # loaded machine 0.5 s could pass before the first iteration, leaving nothing to resume.
    options = {"init": "polynomial", "checkpoint": tmp_path / "checkpoint.json"}
    sent = threading.Event()

    def press_ctrl_c(progress):
        if progress["total_iterations"] >= 2 and not sent.is_set():
            sent.set()
            _thread.interrupt_main()

    with pytest.raises(KeyboardInterrupt):
        flex.optimize(TASK1, callback=press_ctrl_c, **options)
    assert sent.is_set()
    # The interrupted run left its checkpoint, and a run with the same options resumes it (here
    # stopped again at its first report: the checkpoint's point, J and counters).
    checkpoint = json.loads(options["checkpoint"].read_text())
    done = checkpoint["resume"]["iterations"]
    assert done > 0
    resumed = flex.optimize(
        TASK1, resume=options["checkpoint"], callback=lambda e: False, **options
    )
    assert resumed.interrupted
    assert resumed.iterations == done
    # (J at the same point, integrated afresh: to the integration's tolerance.)
    assert abs(resumed.costs.total / checkpoint["value"] - 1.0) < 1e-8
    # Another task's options do not resume it.
    with pytest.raises(flex.InputError, match="different run: the optimiser's options differ"):
        flex.optimize(TASK1, resume=options["checkpoint"], init="polynomial", knots=7)


def test_coupling_map_over_the_testbeds_joints():
    cmap = flex.coupling_map(TASK1, joints=("shoulder", "elbow"), grid=(9, 7))
    assert cmap.joints == ("shoulder", "elbow")
    assert cmap.lambda_max.shape == (9, 7) and cmap.q1.shape == (9,) and cmap.q2.shape == (7,)
    assert np.all(cmap.lambda_max >= cmap.lambda_min)
    assert np.ptp(cmap.lambda_max) > 0
    np.testing.assert_allclose(np.hypot(cmap.direction_1, cmap.direction_2), 1.0, atol=1e-12)


def test_identify_fits_the_hinge_to_the_measured_frequency():
    records = sorted((ROOT / "data").glob("*.csv"))
    ident = flex.identify(records, TESTBED, free=["hinge.stiffness"])
    measured = ident.measured_frequencies_hz[0]
    assert abs(ident.model_frequencies_hz_after[0] / measured - 1.0) < 1e-3
    p = ident.parameters["elbow.hinge.stiffness"]
    assert p["after"] != p["before"]
    assert "[[joint]]" in ident.model_toml


def test_the_example_tour_runs_and_draws_its_figures(tmp_path):
    pytest.importorskip("matplotlib")
    script = ROOT / "python" / "examples" / "testbed_tour.py"
    out = subprocess.run(
        [sys.executable, script, "--quick", "--out", tmp_path],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "optimised: J = " in out.stdout
    for name in ("trajectories.png", "progress.png", "coupling_map.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name

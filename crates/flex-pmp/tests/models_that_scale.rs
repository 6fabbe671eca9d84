//! Fine meshes, structural damping and gravity's sag in the planning problem: modal reduction
//! keeps a fine mesh's polynomial Strain, the boundary states are the static equilibria (the
//! benchmarks' unchanged), the energy check accounts for damping, and the dynamic strain
//! measure has an exact gradient.

use flex_cvode::Integrator;
use flex_multibody::desc::LinkDesc;
use flex_pmp::input::QuinticInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integration_warning, integrator_options, simulate, Analysis};
use flex_pmp::task::{load_task, parse_task, Rest, StrainMeasure, Task};
use std::path::PathBuf;

const TASKS: [&str; 6] = [
    "remspatial",
    "remgravity-slow",
    "remgravity-fast",
    "laura-sara",
    "testbed-task1",
    "testbed-task2",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn task(name: &str) -> Task {
    load_task(&root().join("tasks").join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

/// `task` with every flexible link meshed, reduced and damped as given.
fn remesh(mut t: Task, elements: usize, modes: Option<usize>, damping_ratio: f64) -> Task {
    for j in &mut t.model.joints {
        if let LinkDesc::Flexible(f) = &mut j.link {
            f.elements = elements;
            f.modes = modes;
            f.damping_ratio = damping_ratio;
        }
    }
    t
}

fn polynomial(p: &Problem) -> Analysis {
    let input = QuinticInput::new(p).unwrap();
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).unwrap();
    let sol = simulate(p, &input, &mut integ).unwrap();
    analyse(p, &sol, &input, &[]).unwrap()
}

/// The full 4-element testbed's polynomial Strain on testbed-task1 (`flex simulate` on that
/// mesh: 116 459 steps; docs/results.md).
const STRAIN_4_ELEMENTS: f64 = 6.5148e-4;

/// Testbed with 8 and 16 elements, 2 modes kept: the polynomial Strain of task 1 within 0.5 % of
/// the full 4-element model's, at the cost of a 3-coordinate model.
#[test]
fn two_modes_of_a_fine_mesh_keep_the_polynomial_strain() {
    for elements in [8, 16] {
        let p = Problem::new(remesh(task("testbed-task1"), elements, Some(2), 0.0)).unwrap();
        assert_eq!(p.model.n_elastic(), 3);
        let a = polynomial(&p);
        let rel = a.costs.strain / STRAIN_4_ELEMENTS - 1.0;
        eprintln!(
            "testbed-task1, {elements} elements, 2 modes: Strain {:.6e} ({rel:+.2e} against 4 full elements), energy check {:.1e}",
            a.costs.strain, a.energy_check_max_rel_error
        );
        assert!(rel.abs() < 5e-3, "{elements} elements: {rel:e}");
        assert!(a.energy_check_max_rel_error < 1e-6);
    }
}

/// Every benchmark task starts and ends where q_e = 0 is the static equilibrium: the default
/// `rest = "equilibrium"` gives the same boundary states as `"undeformed"` and the same
/// polynomial costs (to 1e-9 relative; in fact bit for bit).
#[test]
fn benchmark_tasks_are_unchanged_by_the_equilibrium_rest() {
    for name in TASKS {
        let t = task(name);
        assert_eq!(t.rest, Rest::Equilibrium);
        let eq = Problem::new(t.clone()).unwrap();
        let undeformed = Problem::new(Task {
            rest: Rest::Undeformed,
            ..t
        })
        .unwrap();
        for (a, b) in eq
            .x0
            .iter()
            .chain(&eq.xd)
            .zip(undeformed.x0.iter().chain(&undeformed.xd))
        {
            assert!(
                (a - b).abs() <= 1e-15,
                "{name}: {:?} vs {:?}",
                eq.x0,
                undeformed.x0
            );
        }
        let (ca, cb) = (polynomial(&eq).costs, polynomial(&undeformed).costs);
        for (a, b) in [
            (ca.final_, cb.final_),
            (ca.strain, cb.strain),
            (ca.inputs, cb.inputs),
            (ca.total, cb.total),
        ] {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "{name}: {ca:?} vs {cb:?}");
        }
    }
}

/// REMGRAVITY with the elbow locked at 90°: the beam bends in the vertical plane and sags under
/// its payload. A slow shoulder slew cannot bend it further (the bending plane is vertical), so
/// from its equilibrium it ends at rest in its equilibrium; from the undeformed state it
/// vibrates about the sag for the whole move, and ends far from the (undeformed) goal.
fn sag_task(rest: &str, strain: &str) -> Task {
    let text = format!(
        r#"
model = "../models/remgravity.toml"
duration = 5.0
knots = 50
alpha = 0.1
beta = 10.0
gamma = 1e-10
rest = "{rest}"
strain = "{strain}"
locked = ["elbow"]
[start]
shoulder = -90.0
elbow = 90.0
[goal]
shoulder = 90.0
elbow = 90.0
"#
    );
    parse_task(&text, &root().join("tasks/sag.toml")).unwrap()
}

#[test]
fn a_sagging_arm_starts_and_ends_in_its_equilibrium() {
    let eq = Problem::new(sag_task("equilibrium", "total")).unwrap();
    let undeformed = Problem::new(sag_task("undeformed", "total")).unwrap();
    let m = eq.model.n_rigid();
    assert!(eq.x0[m].abs() > 0.01, "the sag: {:?}", eq.x0);
    let (a, b) = (polynomial(&eq), polynomial(&undeformed));
    let ratio = b.costs.final_ / a.costs.final_;
    eprintln!(
        "sag task: Final {:.3e} from the equilibrium, {:.3e} undeformed (ratio {ratio:.3e}); Strain {:.3e} / {:.3e}",
        a.costs.final_, b.costs.final_, a.costs.strain, b.costs.strain
    );
    assert!(ratio >= 100.0, "ratio {ratio}");
    // The dynamic measure removes the sag's static strain, which dominates the total.
    let dynamic = Problem::new(sag_task("equilibrium", "dynamic")).unwrap();
    let d = polynomial(&dynamic);
    eprintln!("dynamic Strain {:.3e}", d.costs.strain);
    assert!(
        d.costs.strain < 1e-3 * a.costs.strain,
        "{} vs {}",
        d.costs.strain,
        a.costs.strain
    );
    assert_eq!(d.costs.final_, a.costs.final_);
}

/// The dynamic strain's gradient (the costate's Q x term) against central differences of the
/// integrand, at states off the equilibrium and away from it in the joint angles.
#[test]
fn dynamic_strain_gradient_matches_finite_differences() {
    let mut t = sag_task("equilibrium", "dynamic");
    t = remesh(t, 2, Some(3), 0.0);
    assert_eq!(t.strain, StrainMeasure::Dynamic);
    let p = Problem::new(t).unwrap();
    let n = p.model.n_state();
    let m = p.model.n_rigid();
    let mut x = p.x0.clone();
    x[0] = 0.4;
    x[1] = 1.2;
    for a in 0..p.model.n_elastic() {
        x[m + a] *= 1.3;
        x[m + a] += 1e-3 * (a as f64 + 1.0);
    }
    let mut g = vec![0.0; n];
    p.strain_rate_gradient(&x, &mut g);
    let scale = g.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    assert!(scale > 0.0);
    for i in 0..n {
        let h = 1e-6 * x[i].abs().max(1e-2);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[i] += h;
        xm[i] -= h;
        let fd = (p.strain_rate(&xp) - p.strain_rate(&xm)) / (2.0 * h);
        // Truncation ~h² and the equilibrium's Newton tolerance (1e-12 relative) over 2h:
        // 1e-6 of the gradient's scale.
        assert!(
            (fd - g[i]).abs() <= 1e-6 * scale,
            "entry {i}: {} vs FD {fd}",
            g[i]
        );
    }
    // The rates do not enter.
    assert!(g[p.model.n_coords()..].iter().all(|&v| v == 0.0));
}

/// A damped model's energy check balances the joint work against the change of energy plus
/// the work the damping dissipates, which is far from negligible.
#[test]
fn the_energy_check_counts_the_dissipated_work() {
    let p = Problem::new(remesh(task("testbed-task1"), 4, Some(2), 0.02)).unwrap();
    assert!(p.model.is_damped());
    let a = polynomial(&p);
    eprintln!(
        "damped testbed-task1: dissipated {:.3e} J, max strain energy {:.3e} J, energy check {:.1e}",
        a.dissipated_work, a.max_strain_energy, a.energy_check_max_rel_error
    );
    assert!(a.energy_check_max_rel_error < 1e-6);
    assert!(a.dissipated_work > 1e-3 * a.max_strain_energy);
    let undamped =
        polynomial(&Problem::new(remesh(task("testbed-task1"), 4, Some(2), 0.0)).unwrap());
    assert_eq!(undamped.dissipated_work, 0.0);
    // Damping takes energy out of the vibration.
    assert!(a.costs.strain < undamped.costs.strain);
}

/// The warning names `modes` when a fine mesh's highest frequency would take hundreds of
/// thousands of steps, and is silent for the reduced mesh and the benchmarks.
#[test]
fn fine_meshes_are_warned_about() {
    let fine = Problem::new(remesh(task("testbed-task1"), 8, None, 0.0)).unwrap();
    let w = integration_warning(&fine).expect("a warning for 8 full elements");
    eprintln!("{w}");
    assert!(
        w.contains("modes = 2") && w.contains("\"elbow\"") && w.contains("Hz"),
        "{w}"
    );
    let reduced = Problem::new(remesh(task("testbed-task1"), 8, Some(2), 0.0)).unwrap();
    assert_eq!(integration_warning(&reduced), None);
    for name in TASKS {
        assert_eq!(
            integration_warning(&Problem::new(task(name)).unwrap()),
            None,
            "{name}"
        );
    }
}

//! Trajectory files (`trajectory.csv`): a simulated motion sampled at increasing times, as
//! `flex simulate`, `flex optimize` and `flex compare` write it, and as experiments read it
//! back as their desired motion.
//!
//! Columns (documented in `docs/commands.md`): `t` (s); per joint in chain order `q_<joint>`
//! (rad), then `qd_<joint>` (rad/s), then `u_<joint>` (rad/s²); per elastic coordinate
//! `qe_<coord>` (m or rad), then `qed_<coord>`; `strain_energy` (J); `tau_<joint>` (N·m);
//! `energy_residual` (1). A reader needs only `t`, `q_` and `qd_` of its joints (`u_` and
//! `strain_energy` when present); other columns are ignored.

use super::table::Table;
use super::WriteError;
use crate::problem::Problem;
use crate::simulate::Analysis;
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_multibody::file::FileError;
use std::path::Path;

/// The time column, s.
pub const TIME: &str = "t";
/// The strain-energy column, J.
pub const STRAIN_ENERGY: &str = "strain_energy";
/// The energy-check column (dimensionless).
pub const ENERGY_RESIDUAL: &str = "energy_residual";

/// The angle column of `joint` (rad).
pub fn angle_column(joint: &str) -> String {
    format!("q_{joint}")
}

/// The rate column of `joint` (rad/s).
pub fn rate_column(joint: &str) -> String {
    format!("qd_{joint}")
}

/// The acceleration (input) column of `joint` (rad/s²).
pub fn acceleration_column(joint: &str) -> String {
    format!("u_{joint}")
}

/// Names of the elastic coordinates in the model's order: for each flexible link in chain
/// order, `<joint>_hinge` if it has a virtual hinge, then `<joint>_w<k>`, `<joint>_theta<k>`
/// (deflection and slope of node k = 1..elements, root to tip), or `<joint>_eta<k>` (modal
/// amplitude k = 1..modes) for a link that keeps `modes`.
pub fn elastic_names(desc: &ChainDesc) -> Vec<String> {
    let mut names = Vec::new();
    for j in &desc.joints {
        if let LinkDesc::Flexible(f) = &j.link {
            if f.hinge.is_some() {
                names.push(format!("{}_hinge", j.name));
            }
            match f.modes {
                // Modal amplitudes η_k (m), `<joint>_eta<k>`.
                Some(modes) => names.extend((1..=modes).map(|k| format!("{}_eta{k}", j.name))),
                None => {
                    for k in 1..=f.elements {
                        names.push(format!("{}_w{k}", j.name));
                        names.push(format!("{}_theta{k}", j.name));
                    }
                }
            }
        }
    }
    names
}

/// The header of a trajectory file of the model `desc`: t, q_, qd_, u_ per joint, qe_, qed_
/// per elastic coordinate, strain_energy, tau_ per joint, energy_residual.
pub fn header(desc: &ChainDesc) -> Vec<String> {
    let joints: Vec<&str> = desc.joints.iter().map(|j| j.name.as_str()).collect();
    let elastic = elastic_names(desc);
    let mut h = vec![TIME.to_owned()];
    h.extend(joints.iter().map(|j| angle_column(j)));
    h.extend(joints.iter().map(|j| rate_column(j)));
    h.extend(joints.iter().map(|j| acceleration_column(j)));
    for prefix in ["qe", "qed"] {
        h.extend(elastic.iter().map(|e| format!("{prefix}_{e}")));
    }
    h.push(STRAIN_ENERGY.to_owned());
    h.extend(joints.iter().map(|j| format!("tau_{j}")));
    h.push(ENERGY_RESIDUAL.to_owned());
    h
}

/// The most rows a trajectory file is written with (`flex simulate --samples`): 100 000 rows of
/// a two-joint model are about 25 MB of CSV, and each figure drawn from them a few MB.
pub const MAX_SAMPLES: usize = 100_000;

/// `samples` (≥ 2) times spaced uniformly over [0, `t_end`] s, the first 0 and the last exactly
/// `t_end`: the rows of a trajectory file.
pub fn sample_times(t_end: f64, samples: usize) -> Vec<f64> {
    let last = samples.saturating_sub(1);
    (0..samples)
        .map(|k| {
            if k == last {
                t_end
            } else {
                t_end * k as f64 / last as f64
            }
        })
        .collect()
}

/// The trajectory table of an analysed simulation of `problem`: one row per sample.
pub fn trajectory_table(problem: &Problem, analysis: &Analysis) -> Result<Table, WriteError> {
    let model = &problem.model;
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let header = header(model.desc());
    let columns = 1 + 3 * m + 2 * s + 1 + m + 1;
    if header.len() != columns {
        return Err(WriteError::Shape {
            what: format!(
                "the columns of the model {}'s trajectory",
                problem.task.model_path.display()
            ),
            expected: columns,
            got: header.len(),
        });
    }
    let mut table = Table::new(header);
    let nc = m + s;
    let mut row = Vec::with_capacity(columns);
    for sample in &analysis.samples {
        let x = &sample.x;
        row.clear();
        row.push(sample.t);
        row.extend_from_slice(&x[..m]);
        row.extend_from_slice(&x[nc..nc + m]);
        row.extend_from_slice(&sample.u);
        row.extend_from_slice(&x[m..nc]);
        row.extend_from_slice(&x[nc + m..]);
        row.push(sample.strain_energy);
        row.extend_from_slice(&sample.tau);
        row.push(sample.energy_residual);
        // Adding +0 turns −0 (a locked joint's quintic, 0·(−1)) into 0, which reads better.
        for v in &mut row {
            *v += 0.0;
        }
        table.push(&row);
    }
    Ok(table)
}

/// The joint columns of a trajectory file: what a desired motion needs.
#[derive(Debug, Clone, PartialEq)]
pub struct JointHistory {
    /// Sample times, s, strictly increasing (at least two).
    pub t: Vec<f64>,
    /// Angles, rad: `q[j][k]` is joint j (in the order asked for) at sample k.
    pub q: Vec<Vec<f64>>,
    /// Rates, rad/s, same layout.
    pub qd: Vec<Vec<f64>>,
    /// Accelerations, rad/s², same layout, when the file has them for every joint.
    pub u: Option<Vec<Vec<f64>>>,
    /// The planning model's strain energy, J, when the file has it.
    pub strain_energy: Option<Vec<f64>>,
}

/// Reads the columns of `joints` (names) from the trajectory file at `path`.
pub fn read_joint_history(path: &Path, joints: &[&str]) -> Result<JointHistory, FileError> {
    joint_history(&Table::read(path)?, joints)
}

/// The columns of `joints` in a parsed trajectory table.
pub fn joint_history(table: &Table, joints: &[&str]) -> Result<JointHistory, FileError> {
    let col = |name: &str| -> Result<Vec<f64>, FileError> {
        table.column(name).map(<[f64]>::to_vec).ok_or_else(|| {
            table.header_error(format!(
                "no column `{name}`; a trajectory needs t, q_<joint> (rad) and qd_<joint> (rad/s) for the joints {}",
                joints.join(", ")
            ))
        })
    };
    let t = col(TIME)?;
    if t.len() < 2 {
        return Err(table.file_error(format!(
            "a trajectory needs at least 2 rows, got {}",
            t.len()
        )));
    }
    table.check_increasing(table.index(TIME).unwrap_or(0))?;
    let per_joint = |column: fn(&str) -> String| -> Result<Vec<Vec<f64>>, FileError> {
        joints.iter().map(|j| col(&column(j))).collect()
    };
    let q = per_joint(angle_column)?;
    let qd = per_joint(rate_column)?;
    let u = if joints
        .iter()
        .all(|j| table.column(&acceleration_column(j)).is_some())
    {
        Some(per_joint(acceleration_column)?)
    } else {
        None
    };
    Ok(JointHistory {
        t,
        q,
        qd,
        u,
        strain_energy: table.column(STRAIN_ENERGY).map(<[f64]>::to_vec),
    })
}

/// The configurations of a trajectory file: what drawing the arm needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Configurations {
    /// Sample times, s, strictly increasing (at least two).
    pub t: Vec<f64>,
    /// Per sample, the model's coordinates q = (q_r rad, q_e m or rad) in the model's order.
    pub q: Vec<Vec<f64>>,
}

/// The configurations in a parsed trajectory table of the model `desc`: its `t`, `q_<joint>`
/// and `qe_<coord>` columns.
pub fn configurations(table: &Table, desc: &ChainDesc) -> Result<Configurations, FileError> {
    let mut names: Vec<String> = desc.joints.iter().map(|j| angle_column(&j.name)).collect();
    names.extend(elastic_names(desc).iter().map(|e| format!("qe_{e}")));
    let columns = names
        .iter()
        .map(|n| {
            table.column(n).ok_or_else(|| {
                table.header_error(format!(
                    "no column `{n}`: drawing the model {} needs t, q_<joint> and qe_<coord> (as trajectory.csv has them)",
                    desc.name
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let t = table
        .column(TIME)
        .ok_or_else(|| table.header_error("no column `t`"))?
        .to_vec();
    if t.len() < 2 {
        return Err(table.file_error(format!(
            "a trajectory needs at least 2 rows, got {}",
            t.len()
        )));
    }
    table.check_increasing(table.index(TIME).unwrap_or(0))?;
    let q = (0..t.len())
        .map(|k| columns.iter().map(|c| c[k]).collect())
        .collect();
    Ok(Configurations { t, q })
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_multibody::file::load_model;
    use flex_multibody::Model;
    use std::path::PathBuf;

    fn model(name: &str) -> Model {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../models")
            .join(format!("{name}.toml"));
        Model::new(load_model(&path).unwrap())
    }

    /// The names follow the model's own coordinate layout: each beam's first coordinate (the
    /// model's `first_coord`) is named `<joint>_w1`, a hinge sits just before it.
    #[test]
    fn elastic_names_match_the_model_layout() {
        for name in ["remspatial", "laura-sara", "testbed"] {
            let model = model(name);
            let names = elastic_names(model.desc());
            assert_eq!(names.len(), model.n_elastic(), "{name}");
            let m = model.n_rigid();
            for beam in model.beams() {
                let joint = &model.desc().joints[beam.link].name;
                let first = beam.first_coord - m;
                assert_eq!(names[first], format!("{joint}_w1"), "{name}");
                assert_eq!(names[first + 1], format!("{joint}_theta1"), "{name}");
            }
        }
        let tb = elastic_names(model("testbed").desc());
        assert_eq!(tb, ["elbow_hinge", "elbow_w1", "elbow_theta1"]);
        let h = header(model("testbed").desc());
        assert_eq!(
            h.join(","),
            "t,q_shoulder,q_elbow,qd_shoulder,qd_elbow,u_shoulder,u_elbow,qe_elbow_hinge,qe_elbow_w1,\
             qe_elbow_theta1,qed_elbow_hinge,qed_elbow_w1,qed_elbow_theta1,strain_energy,tau_shoulder,\
             tau_elbow,energy_residual"
        );
    }

    #[test]
    fn sample_times_are_uniform_and_end_exactly_at_t() {
        let t = sample_times(4.0, 7);
        assert_eq!(t.len(), 7);
        assert_eq!(t[0], 0.0);
        assert_eq!(t[6], 4.0);
        for w in t.windows(2) {
            assert!((w[1] - w[0] - 4.0 / 6.0).abs() <= 1e-15);
        }
    }

    #[test]
    fn reads_the_joint_columns_it_needs() {
        let p = Path::new("traj.csv");
        let parse = |text: &str| Table::parse(text, p).unwrap();
        let text = "t,q_a,qd_a,u_a,extra\n0,0,0,1,9\n1,0.5,1,1,9\n2,2,2,1,9\n";
        let h = joint_history(&parse(text), &["a"]).unwrap();
        assert_eq!((h.t.len(), h.q[0][1], h.qd[0][2]), (3, 0.5, 2.0));
        assert_eq!(h.u.unwrap()[0], [1.0, 1.0, 1.0]);
        assert!(h.strain_energy.is_none());
        let e = joint_history(&parse(text), &["b"]).unwrap_err().to_string();
        assert!(e.starts_with("traj.csv:1: no column `q_b`"), "{e}");
        let e = joint_history(&parse("t,q_a,qd_a\n0,0,0\n0,1,1\n"), &["a"]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("traj.csv:3: column 1 `t`: must increase strictly"),
            "{e}"
        );
        let e = joint_history(&parse("t,q_a,qd_a\n0,0,0\n"), &["a"]).unwrap_err();
        assert!(e.to_string().contains("at least 2 rows, got 1"), "{e}");
        let h = joint_history(
            &parse("t,q_a,qd_a,strain_energy\n0,0,0,1\n1,1,1,2\n"),
            &["a"],
        );
        let h = h.unwrap();
        assert!(h.u.is_none());
        assert_eq!(h.strain_energy.unwrap(), [1.0, 2.0]);
    }

    #[test]
    fn reads_configurations_in_the_models_order() {
        let desc = model("testbed").desc().clone();
        let p = Path::new("traj.csv");
        let text = "t,q_elbow,q_shoulder,qe_elbow_theta1,qe_elbow_hinge,qe_elbow_w1\n0,1,2,3,4,5\n1,6,7,8,9,10\n";
        let c = configurations(&Table::parse(text, p).unwrap(), &desc).unwrap();
        assert_eq!(c.t, [0.0, 1.0]);
        assert_eq!(c.q[1], [7.0, 6.0, 9.0, 10.0, 8.0]);
        let e = configurations(&Table::parse("t,q_shoulder\n0,0\n1,1\n", p).unwrap(), &desc)
            .unwrap_err();
        assert!(e.to_string().contains("no column `q_elbow`"), "{e}");
    }
}

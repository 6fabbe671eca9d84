//! Desired joint trajectories read from a trajectory file (`flex_pmp::formats::trajectory`,
//! the file `flex simulate`, `flex optimize` and `flex compare` write): columns `t` (s),
//! `q_<joint>` (rad), `qd_<joint>` (rad/s) and optionally `u_<joint>` (rad/s²); other columns
//! are ignored.

use crate::error::Result;
use flex_pmp::formats::trajectory::{read_joint_history, JointHistory};
use std::path::Path;

/// A desired trajectory sampled at increasing times, linearly interpolated between samples and
/// held at its end values outside them.
#[derive(Debug, Clone, PartialEq)]
pub struct DesiredTrajectory {
    /// Sample times, s, strictly increasing.
    pub t: Vec<f64>,
    /// Angles, rad: `q[j][k]` is joint j at sample k.
    pub q: Vec<Vec<f64>>,
    /// Rates, rad/s, same layout.
    pub qd: Vec<Vec<f64>>,
    /// Accelerations, rad/s², same layout, when the file has them.
    pub u: Option<Vec<Vec<f64>>>,
}

/// Index i and weight w with t between `ts[i]` and `ts[i+1]`: value = (1−w)·v[i] + w·v[i+1].
pub(crate) fn bracket(ts: &[f64], t: f64) -> (usize, f64) {
    let n = ts.len();
    if n < 2 || t <= ts[0] {
        return (0, 0.0);
    }
    if t >= ts[n - 1] {
        return (n - 2, 1.0);
    }
    let i = ts.partition_point(|&x| x <= t) - 1;
    (i, (t - ts[i]) / (ts[i + 1] - ts[i]))
}

impl DesiredTrajectory {
    /// Reads the trajectory of `joints` (names in chain order) from `path`.
    pub fn read(path: &Path, joints: &[&str]) -> Result<Self> {
        Ok(Self::from_history(read_joint_history(path, joints)?))
    }

    /// The trajectory of a trajectory file's joint columns.
    pub fn from_history(history: JointHistory) -> Self {
        let JointHistory { t, q, qd, u, .. } = history;
        DesiredTrajectory { t, q, qd, u }
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.q.len()
    }

    /// First and last sample times, s.
    pub fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// Angles (rad) and rates (rad/s) at `t` (s), into `q` and `qd`.
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64]) {
        let (i, w) = bracket(&self.t, t);
        for j in 0..self.joints() {
            q[j] = (1.0 - w) * self.q[j][i] + w * self.q[j][i + 1];
            qd[j] = (1.0 - w) * self.qd[j][i] + w * self.qd[j][i + 1];
        }
    }

    /// Accelerations (rad/s²) at `t`: the `u_` columns if present, else the slope of the
    /// rates between the bracketing samples.
    pub fn accel(&self, t: f64, u: &mut [f64]) {
        let (i, w) = bracket(&self.t, t);
        for j in 0..self.joints() {
            u[j] = match &self.u {
                Some(uu) => (1.0 - w) * uu[j][i] + w * uu[j][i + 1],
                None => (self.qd[j][i + 1] - self.qd[j][i]) / (self.t[i + 1] - self.t[i]),
            };
        }
    }

    /// The quintic of eq. 4.1 from `start` to `goal` (rad) over `duration` s, sampled at
    /// `samples` uniform times including both ends (for tests and for runs without a file).
    pub fn quintic(start: &[f64], goal: &[f64], duration: f64, samples: usize) -> Self {
        let n = samples.max(2);
        let t: Vec<f64> = (0..n)
            .map(|k| duration * k as f64 / (n - 1) as f64)
            .collect();
        let mut q = vec![Vec::with_capacity(n); start.len()];
        let mut qd = q.clone();
        let mut u = q.clone();
        for (j, (&a, &b)) in start.iter().zip(goal).enumerate() {
            for &tk in &t {
                let (x, v, acc) = flex_pmp::quintic::quintic(a, b, duration, tk);
                q[j].push(x);
                qd[j].push(v);
                u[j].push(acc);
            }
        }
        DesiredTrajectory {
            t,
            q,
            qd,
            u: Some(u),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_pmp::formats::trajectory::joint_history;
    use flex_pmp::formats::Table;

    #[test]
    fn interpolates_and_holds_the_ends() {
        let text = "t,q_a,qd_a,u_a,extra\n0,0,0,1,9\n1,0.5,1,1,9\n2,2,2,1,9\n";
        let table = Table::parse(text, Path::new("traj.csv")).unwrap();
        let tr = DesiredTrajectory::from_history(joint_history(&table, &["a"]).unwrap());
        let (mut q, mut qd) = ([0.0], [0.0]);
        tr.eval(1.5, &mut q, &mut qd);
        assert_eq!((q[0], qd[0]), (1.25, 1.5));
        tr.eval(5.0, &mut q, &mut qd);
        assert_eq!((q[0], qd[0]), (2.0, 2.0));
        tr.eval(-1.0, &mut q, &mut qd);
        assert_eq!((q[0], qd[0]), (0.0, 0.0));
    }
}

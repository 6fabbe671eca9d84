//! Models whose rigid kinematics and inertias come from a URDF file (`urdf = "arm.urdf"` in the
//! model file), parsed by the `urdf-rs` crate; the model file's `[links.<name>]` tables make
//! named URDF links flexible (docs/model-format.md, "URDF").
//!
//! The URDF must be a serial chain: from its root link, revolute or continuous joints one after
//! another, with any number of `fixed` joints hanging bodies on the links. Each moving joint
//! becomes a model joint (its name, axis, origin and limits); the link it moves becomes a rigid
//! link with the URDF link's inertial, and every link fixed to it becomes a rigid attachment
//! (a body at the link's root site). A link named by a `[links.<name>]` table is instead that
//! table's link (rigid or flexible, with the table's mass and attachments): the URDF then gives
//! only the joint that moves it, and its own inertial and the links fixed to it are not used.
//!
//! The model's frames are all parallel to the inertial frame at zero joint angles; URDF frames
//! may be rotated (`rpy`), so every URDF vector and tensor is expressed in the inertial frame's
//! axes at zero joint angles.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use super::build::link as link_table;
use super::limits::{read_input, MAX_ELASTIC_COORDINATES, MAX_JOINTS};
use super::raw::RawLink;
use super::source::{KeyPath, Source};
use super::FileError;
use crate::desc::{BodyDesc, JointDesc, LinkDesc, RigidLinkDesc, Site};

/// Largest URDF file read, bytes (CAD exports carry long visual and collision sections).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// Relative negative eigenvalue λ_min / max|I| accepted in a URDF inertia tensor (round-off:
/// a rod's or a point's tensor is singular).
const PSD_TOL: f64 = 1e-12;

type Mat3 = [[f64; 3]; 3];

/// The joints of the chain the URDF named `urdf_name` (relative to the model file) describes,
/// with the model file's `[links.<name>]` tables (at `links_key`) replacing the links they name.
pub(super) fn joints(
    src: &Source,
    urdf_key: &KeyPath,
    urdf_name: &str,
    links_key: &KeyPath,
    overlays: BTreeMap<String, RawLink>,
) -> Result<(String, Vec<JointDesc>), FileError> {
    let path = src
        .path()
        .parent()
        .unwrap_or_else(|| Path::new(""))
        .join(urdf_name);
    let text = read_input(&path, MAX_URDF_BYTES, "URDF file").map_err(|e| {
        src.error(
            urdf_key,
            e.message
                .replacen("URDF file", &format!("URDF file {}", path.display()), 1),
        )
    })?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| FileError {
        path: path.clone(),
        line: None,
        key: String::new(),
        message: format!(
            "not a valid URDF: {}",
            e.to_string().trim().replace('\n', "; ")
        ),
    })?;
    let urdf = Urdf {
        path: &path,
        text: &text,
    };
    let chain = urdf.chain(&robot)?;
    let mut overlays: BTreeMap<String, (RawLink, bool)> =
        overlays.into_iter().map(|(k, v)| (k, (v, false))).collect();
    let mut out = Vec::with_capacity(chain.len());
    let mut elastic = 0;
    for (i, step) in chain.iter().enumerate() {
        let j = step.joint;
        let child = &j.child.link;
        // Where the next joint is, from this joint, in inertial axes (None for the last link).
        let next = chain.get(i + 1).map(|n| sub(n.position, step.position));
        let link = match overlays.get_mut(child) {
            Some((raw, used)) => {
                *used = true;
                let raw = std::mem::replace(raw, empty_link());
                link_table(src, &links_key.key(child), raw)?
            }
            None => LinkDesc::Rigid(urdf.rigid_link(step, next)?),
        };
        if let LinkDesc::Flexible(f) = &link {
            elastic += f.modes.unwrap_or(2 * f.elements) + usize::from(f.hinge.is_some());
            if elastic > MAX_ELASTIC_COORDINATES {
                return Err(src.error(
                    &links_key.key(child),
                    format!(
                        "at most {MAX_ELASTIC_COORDINATES} elastic coordinates in the whole model"
                    ),
                ));
            }
        }
        // The joint's origin in the parent link's tip frame: its position less the parent's
        // tip (the previous joint's position plus the parent link's tip vector).
        let origin = match (i, out.last()) {
            (0, _) | (_, None) => step.position,
            (_, Some(prev)) => {
                let prev: &JointDesc = prev;
                sub(
                    sub(step.position, chain[i - 1].position),
                    tip_vector(&prev.link),
                )
            }
        };
        out.push(JointDesc {
            name: j.name.clone(),
            origin: clean(origin),
            axis: step.axis,
            limits: step.limits,
            link,
        });
    }
    if let Some((name, _)) = overlays.iter().find(|(_, (_, used))| !used) {
        let moved: Vec<&str> = chain.iter().map(|s| s.joint.child.link.as_str()).collect();
        return Err(src.error(
            &links_key.key(name),
            format!(
                "{} has no link \"{name}\" moved by a joint; the links its joints move are {}",
                path.display(),
                moved.join(", ")
            ),
        ));
    }
    Ok((robot.name.clone(), out))
}

/// A link table with no keys, left where an overlay was taken.
fn empty_link() -> RawLink {
    RawLink {
        kind: None,
        length: None,
        direction: None,
        mass: None,
        com: None,
        inertia: None,
        bending: None,
        elements: None,
        modes: None,
        damping_ratio: None,
        ei: None,
        youngs_modulus: None,
        width: None,
        thickness: None,
        density: None,
        hinge: None,
        attachment: None,
    }
}

/// The vector from a link's joint to its tip frame, in inertial axes at zero angles.
fn tip_vector(link: &LinkDesc) -> [f64; 3] {
    match link {
        LinkDesc::Rigid(r) => r.direction.map(|d| r.length * d),
        LinkDesc::Flexible(f) => {
            let reach = f.length + f.hinge.as_ref().map_or(0.0, |h| h.radius);
            f.direction.map(|d| reach * d)
        }
    }
}

/// One moving joint of the chain at zero angles: the joint, its position and the orientation of
/// its child link's frame in the inertial frame, its unit axis (inertial axes) and limits.
struct Step<'r> {
    joint: &'r urdf_rs::Joint,
    position: [f64; 3],
    axis: [f64; 3],
    limits: Option<(f64, f64)>,
    /// The links fixed to the child link (itself included), with their positions and
    /// orientations in the inertial frame.
    fixed: Vec<(&'r urdf_rs::Link, [f64; 3], Mat3)>,
}

struct Urdf<'a> {
    path: &'a PathBuf,
    text: &'a str,
}

impl<'a> Urdf<'a> {
    /// An error about the element `<tag name="name">`, located at its line.
    fn error(&self, tag: &str, name: &str, message: impl Into<String>) -> FileError {
        FileError {
            path: self.path.clone(),
            line: element_line(self.text, tag, name),
            key: format!("<{tag} name=\"{name}\">"),
            message: message.into(),
        }
    }

    /// The moving joints from the root link to the tip, with the links fixed to each.
    fn chain<'r>(&self, robot: &'r urdf_rs::Robot) -> Result<Vec<Step<'r>>, FileError> {
        let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
        for l in &robot.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(self.error("link", &l.name, "a second link has this name"));
            }
        }
        let mut joint_names: HashMap<&str, ()> = HashMap::new();
        for j in &robot.joints {
            if joint_names.insert(j.name.as_str(), ()).is_some() {
                return Err(self.error("joint", &j.name, "a second joint has this name"));
            }
        }
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        let mut has_parent: HashMap<&str, &str> = HashMap::new();
        for j in &robot.joints {
            for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !links.contains_key(l.as_str()) {
                    return Err(self.error(
                        "joint",
                        &j.name,
                        format!("{role} link \"{l}\" is not defined in the file"),
                    ));
                }
            }
            if let Some(other) = has_parent.insert(j.child.link.as_str(), j.name.as_str()) {
                return Err(self.error(
                    "joint",
                    &j.name,
                    format!(
                        "link \"{}\" is already the child of joint \"{other}\": a URDF is a tree",
                        j.child.link
                    ),
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        if robot.joints.iter().filter(|j| moving(j)).count() > MAX_JOINTS {
            return Err(FileError::whole_file(
                self.path,
                format!("at most {MAX_JOINTS} moving joints"),
            ));
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !has_parent.contains_key(n))
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(FileError::whole_file(
                    self.path,
                    "no root link (every link is a joint's child, or there are no links)",
                ))
            }
            [a, b, ..] => {
                return Err(self.error(
                    "link",
                    b,
                    format!("a second root link (\"{a}\" is one): the links must form one tree"),
                ))
            }
        };
        let mut steps = Vec::new();
        // The base and what is fixed to it: its inertias do not move.
        let mut group = self.fixed_group(links[root], [0.0; 3], identity(), &links, &children)?;
        let mut visited: Vec<&str> = group.iter().map(|(l, _, _)| l.name.as_str()).collect();
        loop {
            let mut next: Option<&urdf_rs::Joint> = None;
            for (l, _, _) in &group {
                for j in children.get(l.name.as_str()).into_iter().flatten() {
                    if moving(j) {
                        if let Some(first) = next {
                            return Err(self.error(
                                "joint",
                                &j.name,
                                format!(
                                    "a second moving joint below link \"{}\" (joint \"{}\" is one): a model is a serial chain",
                                    l.name, first.name
                                ),
                            ));
                        }
                        next = Some(j);
                    }
                }
            }
            let Some(j) = next else { break };
            let (parent_pos, parent_rot) = group
                .iter()
                .find(|(l, _, _)| l.name == j.parent.link)
                .map(|(_, p, r)| (*p, *r))
                .expect("the joint's parent is in the group it was found under");
            let (position, rotation) = self.place(j, parent_pos, parent_rot)?;
            let axis = self.axis(j, rotation)?;
            let limits = self.limits(j)?;
            group = self.fixed_group(
                links[j.child.link.as_str()],
                position,
                rotation,
                &links,
                &children,
            )?;
            visited.extend(group.iter().map(|(l, _, _)| l.name.as_str()));
            steps.push(Step {
                joint: j,
                position,
                axis,
                limits,
                fixed: group.clone(),
            });
        }
        if let Some(l) = robot
            .links
            .iter()
            .find(|l| !visited.contains(&l.name.as_str()))
        {
            return Err(self.error(
                "link",
                &l.name,
                format!("not connected to the root link \"{root}\" (its joints form a loop)"),
            ));
        }
        if steps.is_empty() {
            return Err(FileError::whole_file(
                self.path,
                "no revolute or continuous joint: a model needs at least one",
            ));
        }
        Ok(steps)
    }

    /// `link` and every link fixed to it (through `fixed` joints), each with its position and
    /// orientation in the inertial frame.
    #[allow(clippy::type_complexity)]
    fn fixed_group<'r>(
        &self,
        link: &'r urdf_rs::Link,
        position: [f64; 3],
        rotation: Mat3,
        links: &HashMap<&str, &'r urdf_rs::Link>,
        children: &HashMap<&str, Vec<&'r urdf_rs::Joint>>,
    ) -> Result<Vec<(&'r urdf_rs::Link, [f64; 3], Mat3)>, FileError> {
        let mut out = vec![(link, position, rotation)];
        let mut k = 0;
        while k < out.len() {
            let (l, p, r) = out[k];
            for j in children.get(l.name.as_str()).into_iter().flatten() {
                if matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                    let (pc, rc) = self.place(j, p, r)?;
                    out.push((links[j.child.link.as_str()], pc, rc));
                } else if !moving(j) {
                    return Err(self.error(
                        "joint",
                        &j.name,
                        format!(
                            "type {:?}: a model's joints are revolute or continuous, and fixed ones hang bodies on links",
                            j.joint_type
                        )
                        .to_lowercase(),
                    ));
                }
            }
            k += 1;
        }
        Ok(out)
    }

    /// The child frame of `j` in the inertial frame, from its parent's.
    fn place(
        &self,
        j: &urdf_rs::Joint,
        parent_pos: [f64; 3],
        parent_rot: Mat3,
    ) -> Result<([f64; 3], Mat3), FileError> {
        let xyz = j.origin.xyz.0;
        let rpy = j.origin.rpy.0;
        if !xyz.iter().chain(&rpy).all(|v| v.is_finite()) {
            return Err(self.error("joint", &j.name, "origin: xyz and rpy must be finite"));
        }
        Ok((
            add(parent_pos, mul_vec(parent_rot, xyz)),
            mul(parent_rot, rpy_matrix(rpy)),
        ))
    }

    fn axis(&self, j: &urdf_rs::Joint, rotation: Mat3) -> Result<[f64; 3], FileError> {
        let a = j.axis.xyz.0;
        let n = norm(a);
        if !(n.is_finite() && n > 0.0) {
            return Err(self.error(
                "joint",
                &j.name,
                format!("axis: must be a finite non-zero vector, got {a:?}"),
            ));
        }
        Ok(clean(mul_vec(rotation, a.map(|x| x / n))))
    }

    fn limits(&self, j: &urdf_rs::Joint) -> Result<Option<(f64, f64)>, FileError> {
        match j.joint_type {
            urdf_rs::JointType::Continuous => Ok(None),
            _ => {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(self.error(
                        "joint",
                        &j.name,
                        format!(
                            "limit: a revolute joint needs lower < upper (rad), got lower = {lo}, upper = {hi} (a joint without limits is type=\"continuous\")"
                        ),
                    ));
                }
                Ok(Some((lo, hi)))
            }
        }
    }

    /// The inertial of `l` in inertial axes: mass (kg), centre of mass relative to `from` (m),
    /// inertia about the centre of mass (kg·m²); `None` for a massless, inertia-free frame.
    fn inertial(
        &self,
        l: &urdf_rs::Link,
        position: [f64; 3],
        rotation: Mat3,
        from: [f64; 3],
    ) -> Result<Option<(f64, [f64; 3], Mat3)>, FileError> {
        let i = &l.inertial;
        let m = i.mass.value;
        let t = &i.inertia;
        let local = [
            [t.ixx, t.ixy, t.ixz],
            [t.ixy, t.iyy, t.iyz],
            [t.ixz, t.iyz, t.izz],
        ];
        let values = [m, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
        let pose = i.origin.xyz.0.iter().chain(&i.origin.rpy.0);
        if !values.iter().chain(pose).all(|v| v.is_finite()) {
            return Err(self.error("link", &l.name, "inertial: every value must be finite"));
        }
        if m < 0.0 {
            return Err(self.error(
                "link",
                &l.name,
                format!("inertial: mass must be ≥ 0 kg, got {m}"),
            ));
        }
        let r = mul(rotation, rpy_matrix(i.origin.rpy.0));
        let inertia = mul(mul(r, local), transpose(r));
        let scale = inertia
            .iter()
            .flatten()
            .fold(0.0_f64, |s, x| s.max(x.abs()));
        if m == 0.0 && scale == 0.0 {
            return Ok(None);
        }
        let eig = nalgebra::Matrix3::from_fn(|a, b| inertia[a][b]).symmetric_eigenvalues();
        if eig.min() < -PSD_TOL * scale {
            return Err(self.error(
                "link",
                &l.name,
                format!(
                    "inertial: the inertia tensor is not positive semi-definite (least eigenvalue {:.3e} kg·m²)",
                    eig.min()
                ),
            ));
        }
        let com = sub(add(position, mul_vec(rotation, i.origin.xyz.0)), from);
        Ok(Some((m, clean(com), inertia)))
    }

    /// The rigid link of `step`: the child link's inertial as the link's own, the links fixed to
    /// it as bodies at its root site; its tip at the next joint (`next`, from this joint), or for
    /// the last link at its farthest fixed link, else at twice its centre of mass (a uniform
    /// rod's tip).
    fn rigid_link(&self, step: &Step, next: Option<[f64; 3]>) -> Result<RigidLinkDesc, FileError> {
        let (own, p, r) = step.fixed[0];
        let name = &own.name;
        let Some((mass, com, inertia)) = self.inertial(own, p, r, step.position)? else {
            return Err(self.error(
                "link",
                name,
                "inertial: a rigid link needs a mass > 0 kg (or a [links.<name>] table in the model file)",
            ));
        };
        if mass <= 0.0 {
            return Err(self.error(
                "link",
                name,
                "inertial: a rigid link needs a mass > 0 kg (or a [links.<name>] table in the model file)",
            ));
        }
        let mut bodies = Vec::new();
        for (l, lp, lr) in &step.fixed[1..] {
            if let Some((m, c, i)) = self.inertial(l, *lp, *lr, step.position)? {
                bodies.push(BodyDesc {
                    name: l.name.clone(),
                    site: Site::Root,
                    mass: m,
                    com: c,
                    inertia: i,
                });
            }
        }
        let tip = match next {
            Some(v) => v,
            None => step.fixed[1..]
                .iter()
                .map(|(_, lp, _)| sub(*lp, step.position))
                .max_by(|a, b| norm(*a).total_cmp(&norm(*b)))
                .filter(|v| norm(*v) > 0.0)
                .unwrap_or(com.map(|c| 2.0 * c)),
        };
        let length = norm(tip);
        if !(length > 0.0 && length.is_finite()) {
            return Err(self.error(
                "link",
                name,
                "a rigid link needs a length > 0: the next joint (or, for the last link, a fixed link or the centre of mass) must lie away from its joint",
            ));
        }
        Ok(RigidLinkDesc {
            length,
            direction: clean(tip.map(|x| x / length)),
            mass,
            com,
            inertia,
            bodies,
        })
    }
}

fn moving(j: &urdf_rs::Joint) -> bool {
    matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

/// The 1-based line of the element `<tag ... name="name"`, when it can be found.
fn element_line(text: &str, tag: &str, name: &str) -> Option<usize> {
    let open = format!("<{tag}");
    let mut from = 0;
    while let Some(i) = text[from..].find(&open) {
        let start = from + i;
        let end = text[start..].find('>').map_or(text.len(), |e| start + e);
        let head = &text[start..end];
        let after = head.as_bytes().get(open.len());
        if after.is_some_and(|c| c.is_ascii_whitespace())
            && (head.contains(&format!("name=\"{name}\""))
                || head.contains(&format!("name='{name}'")))
        {
            return Some(text[..start].matches('\n').count() + 1);
        }
        from = start + open.len();
    }
    None
}

/// Rounds components within 1e-15 of zero to zero: the rotations of URDF frames leave
/// round-off where the model file would have exact zeros.
fn clean(v: [f64; 3]) -> [f64; 3] {
    v.map(|x| if x.abs() < 1e-15 { 0.0 } else { x })
}

fn identity() -> Mat3 {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

/// URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
fn rpy_matrix([r, p, y]: [f64; 3]) -> Mat3 {
    if r == 0.0 && p == 0.0 && y == 0.0 {
        return identity();
    }
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

fn mul(a: Mat3, b: Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: Mat3) -> Mat3 {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

fn mul_vec(a: Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        // A yaw of 90° turns x into y.
        let r = rpy_matrix([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let v = mul_vec(r, [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1] - 1.0).abs() < 1e-15);
        // Roll then pitch: Ry(p) Rx(r) applied to z.
        let r = rpy_matrix([0.3, 0.2, 0.0]);
        let v = mul_vec(r, [0.0, 0.0, 1.0]);
        let expect = [
            0.2f64.sin() * 0.3f64.cos(),
            -0.3f64.sin(),
            0.2f64.cos() * 0.3f64.cos(),
        ];
        for k in 0..3 {
            assert!((v[k] - expect[k]).abs() < 1e-15, "{v:?} {expect:?}");
        }
    }

    #[test]
    fn elements_are_found_by_name() {
        let text = "<robot name=\"r\">\n  <link name=\"a\"/>\n  <joint name=\"j\" type=\"fixed\">\n  </joint>\n  <link  name='b'/>\n</robot>";
        assert_eq!(element_line(text, "joint", "j"), Some(3));
        assert_eq!(element_line(text, "link", "b"), Some(5));
        assert_eq!(element_line(text, "link", "c"), None);
    }
}

//! Named scalar parameters of a model description, for perturbing a "truth" model and for
//! identification: `hinge.stiffness`, `elbow.hinge.inertia`, `elbow.ei`, ...
//!
//! A name is `[<joint>.]<parameter>`; the joint may be left out when exactly one link has the
//! parameter. Parameters and units:
//!
//! | name | link | unit |
//! |---|---|---|
//! | `hinge.stiffness` | flexible with hinge | N·m/rad (> 0) |
//! | `hinge.inertia` | flexible with hinge | kg·m² (> 0) |
//! | `hinge.radius` | flexible with hinge | m (≥ 0) |
//! | `ei` | flexible | N·m² (> 0) |
//! | `mass_per_length` | flexible | kg/m (> 0) |
//! | `elements` | flexible | count (≥ 1; set only, not identified) |
//! | `mass` | rigid | kg (> 0) |

use crate::error::{input, Result};
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_multibody::file::limits::{MAX_ELASTIC_COORDINATES, MAX_ELEMENTS};

/// Which scalar of a link a parameter is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// Virtual-hinge torsional stiffness, N·m/rad.
    HingeStiffness,
    /// Virtual-hinge rotational inertia, kg·m².
    HingeInertia,
    /// Virtual-hinge radius, m.
    HingeRadius,
    /// Beam bending stiffness EI, N·m².
    Ei,
    /// Beam mass per length, kg/m.
    MassPerLength,
    /// Number of beam elements (an integer held as f64).
    Elements,
    /// Rigid link mass, kg.
    Mass,
}

impl ParamKind {
    const ALL: [(&'static str, ParamKind); 7] = [
        ("hinge.stiffness", ParamKind::HingeStiffness),
        ("hinge.inertia", ParamKind::HingeInertia),
        ("hinge.radius", ParamKind::HingeRadius),
        ("ei", ParamKind::Ei),
        ("mass_per_length", ParamKind::MassPerLength),
        ("elements", ParamKind::Elements),
        ("mass", ParamKind::Mass),
    ];

    /// The parameter's name without the joint.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, k)| *k == self)
            .map_or("?", |(n, _)| n)
    }

    /// Smallest admissible value (exclusive for all but the radius, which may be 0).
    fn admissible(self, v: f64) -> bool {
        match self {
            ParamKind::HingeRadius => v.is_finite() && v >= 0.0,
            ParamKind::Elements => {
                v.is_finite() && v >= 1.0 && v.fract() == 0.0 && v <= MAX_ELEMENTS as f64
            }
            _ => v.is_finite() && v > 0.0,
        }
    }
}

/// A resolved parameter: joint (link) index and kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Param {
    /// Index of the joint whose link holds the parameter.
    pub joint: usize,
    /// Which parameter.
    pub kind: ParamKind,
}

fn slot(desc: &mut ChainDesc, p: Param) -> Option<&mut f64> {
    match (&mut desc.joints.get_mut(p.joint)?.link, p.kind) {
        (LinkDesc::Flexible(f), ParamKind::HingeStiffness) => {
            f.hinge.as_mut().map(|h| &mut h.stiffness)
        }
        (LinkDesc::Flexible(f), ParamKind::HingeInertia) => {
            f.hinge.as_mut().map(|h| &mut h.inertia)
        }
        (LinkDesc::Flexible(f), ParamKind::HingeRadius) => f.hinge.as_mut().map(|h| &mut h.radius),
        (LinkDesc::Flexible(f), ParamKind::Ei) => Some(&mut f.ei),
        (LinkDesc::Flexible(f), ParamKind::MassPerLength) => Some(&mut f.mass_per_length),
        (LinkDesc::Rigid(r), ParamKind::Mass) => Some(&mut r.mass),
        _ => None,
    }
}

fn has(desc: &ChainDesc, p: Param) -> bool {
    if p.kind == ParamKind::Elements {
        return matches!(
            desc.joints.get(p.joint).map(|j| &j.link),
            Some(LinkDesc::Flexible(_))
        );
    }
    let mut d = desc.clone();
    slot(&mut d, p).is_some()
}

impl Param {
    /// Resolves `name` (`[<joint>.]<parameter>`) against `desc`.
    pub fn parse(desc: &ChainDesc, name: &str) -> Result<Param> {
        let name = name.trim();
        let known = || {
            ParamKind::ALL
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (joint, kind) = match ParamKind::ALL.iter().find(|(n, _)| *n == name) {
            Some(&(_, kind)) => (None, kind),
            None => {
                let (j, rest) = name.split_once('.').ok_or_else(|| {
                    input(format!(
                        "unknown parameter `{name}`; parameters are [<joint>.]{{{}}}",
                        known()
                    ))
                })?;
                let kind = ParamKind::ALL
                    .iter()
                    .find(|(n, _)| *n == rest)
                    .map(|&(_, k)| k)
                    .ok_or_else(|| {
                        input(format!(
                            "unknown parameter `{rest}` in `{name}`; parameters are {}",
                            known()
                        ))
                    })?;
                let idx =
                    desc.joints
                        .iter()
                        .position(|jd| jd.name == j)
                        .ok_or_else(|| {
                            input(format!(
                        "parameter `{name}`: model {} has no joint \"{j}\"; its joints are: {}",
                        desc.name,
                        desc.joints.iter().map(|jd| jd.name.as_str()).collect::<Vec<_>>().join(", ")
                    ))
                        })?;
                (Some(idx), kind)
            }
        };
        match joint {
            Some(i) => {
                let p = Param { joint: i, kind };
                if has(desc, p) {
                    Ok(p)
                } else {
                    Err(input(format!(
                        "parameter `{name}`: the link of joint \"{}\" has no {}",
                        desc.joints[i].name,
                        kind.name()
                    )))
                }
            }
            None => {
                let holders: Vec<usize> = (0..desc.joints.len())
                    .filter(|&i| has(desc, Param { joint: i, kind }))
                    .collect();
                match holders.as_slice() {
                    [i] => Ok(Param { joint: *i, kind }),
                    [] => Err(input(format!("parameter `{name}`: no link of model {} has one", desc.name))),
                    _ => Err(input(format!(
                        "parameter `{name}` is ambiguous: the links of joints {} each have one; write <joint>.{name}",
                        holders.iter().map(|&i| desc.joints[i].name.as_str()).collect::<Vec<_>>().join(", ")
                    ))),
                }
            }
        }
    }

    /// The full dotted name, `<joint>.<parameter>`.
    pub fn full_name(&self, desc: &ChainDesc) -> String {
        format!("{}.{}", desc.joints[self.joint].name, self.kind.name())
    }

    /// The parameter's value in `desc` (in its unit; `elements` as a count).
    pub fn get(&self, desc: &ChainDesc) -> f64 {
        if self.kind == ParamKind::Elements {
            return match &desc.joints[self.joint].link {
                LinkDesc::Flexible(f) => f.elements as f64,
                LinkDesc::Rigid(_) => f64::NAN,
            };
        }
        let mut d = desc.clone();
        slot(&mut d, *self).map_or(f64::NAN, |v| *v)
    }

    /// Sets the parameter in `desc`, rejecting inadmissible values (non-finite, ≤ 0, a
    /// negative radius, a fractional element count).
    pub fn set(&self, desc: &mut ChainDesc, value: f64) -> Result<()> {
        if !self.kind.admissible(value) {
            return Err(input(format!(
                "parameter {}: inadmissible value {value}",
                self.full_name(desc)
            )));
        }
        if self.kind == ParamKind::Elements {
            if let LinkDesc::Flexible(f) = &mut desc.joints[self.joint].link {
                // admissible() guarantees a whole number in [1, MAX_ELEMENTS].
                f.elements = value as usize;
            }
            let elastic: usize = desc
                .joints
                .iter()
                .map(|j| match &j.link {
                    LinkDesc::Flexible(f) => 2 * f.elements + usize::from(f.hinge.is_some()),
                    LinkDesc::Rigid(_) => 0,
                })
                .sum();
            if elastic > MAX_ELASTIC_COORDINATES {
                return Err(input(format!(
                    "parameter {}: {value} elements make {elastic} elastic coordinates, above the ceiling of {MAX_ELASTIC_COORDINATES}",
                    self.full_name(desc)
                )));
            }
            return Ok(());
        }
        let name = self.full_name(desc);
        let s =
            slot(desc, *self).ok_or_else(|| input(format!("parameter {name} does not exist")))?;
        *s = value;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_multibody::file::load_model;
    use std::path::Path;

    fn testbed() -> ChainDesc {
        load_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml"))
            .unwrap()
    }

    #[test]
    fn resolves_and_sets() {
        let mut d = testbed();
        let p = Param::parse(&d, "hinge.stiffness").unwrap();
        assert_eq!(p, Param::parse(&d, "elbow.hinge.stiffness").unwrap());
        assert_eq!(p.get(&d), 672.0);
        p.set(&mut d, 500.0).unwrap();
        assert_eq!(p.get(&d), 500.0);
        let e = Param::parse(&d, "elements").unwrap();
        e.set(&mut d, 3.0).unwrap();
        assert_eq!(e.get(&d), 3.0);
        assert!(e.set(&mut d, 2.5).is_err());
        assert!(p.set(&mut d, -1.0).is_err());
        assert!(Param::parse(&d, "hinge.radius")
            .unwrap()
            .set(&mut d, 0.0)
            .is_ok());
    }

    #[test]
    fn rejects_unknown_and_missing() {
        let d = testbed();
        for bad in [
            "hinge.stifness",
            "wrist.hinge.stiffness",
            "shoulder.hinge.stiffness",
            "nonsense",
        ] {
            assert!(Param::parse(&d, bad).is_err(), "{bad}");
        }
        // Rigid mass exists only on the shoulder link.
        assert_eq!(Param::parse(&d, "mass").unwrap().joint, 0);
    }
}

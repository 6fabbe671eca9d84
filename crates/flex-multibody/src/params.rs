//! Named scalar parameters of a model description, for perturbing a "truth" model, for
//! identification and for robustness sweeps: `hinge.stiffness`, `elbow.hinge.inertia`,
//! `elbow.ei`, ...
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
//!
//! A [`Sweep`] (`<parameter>=±X%`) changes one of them by a few per cent either way, for
//! evaluating trajectories on models that differ from the one they were planned on.

use crate::desc::{ChainDesc, LinkDesc};

/// A parameter name that does not resolve, or a value a parameter cannot take; the message
/// names the parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ParamError(pub String);

type Result<T> = std::result::Result<T, ParamError>;

fn input(msg: impl Into<String>) -> ParamError {
    ParamError(msg.into())
}
use crate::file::limits::{MAX_ELASTIC_COORDINATES, MAX_ELEMENTS};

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

    /// The parameter's SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            ParamKind::HingeStiffness => "N·m/rad",
            ParamKind::HingeInertia => "kg·m²",
            ParamKind::HingeRadius => "m",
            ParamKind::Ei => "N·m²",
            ParamKind::MassPerLength => "kg/m",
            ParamKind::Elements => "",
            ParamKind::Mass => "kg",
        }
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
            let name = self.full_name(desc);
            if let LinkDesc::Flexible(f) = &mut desc.joints[self.joint].link {
                // admissible() guarantees a whole number in [1, MAX_ELEMENTS].
                let elements = value as usize;
                if let Some(k) = f.modes.filter(|&k| k > 2 * elements) {
                    return Err(input(format!(
                        "parameter {name}: {elements} elements have {} coordinates, fewer than the {k} modes the link keeps",
                        2 * elements
                    )));
                }
                f.elements = elements;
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

/// A one-parameter sweep of a model: the parameter at its nominal value times 1 + r for each
/// relative change r, written `<parameter>=±X%` (`elbow.hinge.stiffness=±20%`; `+-` or `+/-`
/// for `±`). The changes are −X, −X/2, 0, +X/2, +X per cent: both ends, the nominal model, and
/// a point between each end and the nominal, enough to see whether a cost grows monotonically
/// or has a minimum off the nominal.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The swept parameter.
    pub param: Param,
    /// Its full name, `<joint>.<parameter>`.
    pub name: String,
    /// Its value in the nominal model (in its unit).
    pub nominal: f64,
    /// The relative changes r (fractions, ascending, one of them 0).
    pub relative: Vec<f64>,
}

impl Sweep {
    /// Parses `<parameter>=±X%` against `desc`; X must lie in (0, 100) and the parameter must
    /// be a continuous one (not `elements`).
    pub fn parse(desc: &ChainDesc, spec: &str) -> Result<Sweep> {
        let bad = |why: &str| {
            input(format!(
                "`{spec}`: {why}; write <parameter>=±X%, e.g. elbow.hinge.stiffness=±20%"
            ))
        };
        let (key, range) = spec.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let param = Param::parse(desc, key)?;
        if param.kind == ParamKind::Elements {
            return Err(bad(
                "`elements` is a count and cannot be changed by a percentage",
            ));
        }
        let range = range.trim();
        let magnitude = ["±", "+/-", "+-"]
            .iter()
            .find_map(|p| range.strip_prefix(p))
            .ok_or_else(|| bad("the change must start with ± (or +-)"))?;
        let percent = magnitude
            .trim()
            .strip_suffix('%')
            .ok_or_else(|| bad("the change must end with %"))?;
        let x: f64 = percent
            .trim()
            .parse()
            .map_err(|_| bad(&format!("`{percent}` is not a number")))?;
        if !(x.is_finite() && x > 0.0 && x < 100.0) {
            return Err(bad(&format!(
                "the change must lie in (0, 100) %, got {x} %"
            )));
        }
        let r = x / 100.0;
        Ok(Sweep {
            param,
            name: param.full_name(desc),
            nominal: param.get(desc),
            relative: vec![-r, -0.5 * r, 0.0, 0.5 * r, r],
        })
    }

    /// The parameter's values (in its unit), one per relative change.
    pub fn values(&self) -> Vec<f64> {
        self.relative
            .iter()
            .map(|r| self.nominal * (1.0 + r))
            .collect()
    }

    /// `desc` with the parameter at each of [`Sweep::values`] (the nominal one unchanged).
    pub fn models(&self, desc: &ChainDesc) -> Result<Vec<ChainDesc>> {
        self.relative
            .iter()
            .map(|&r| {
                let mut d = desc.clone();
                if r != 0.0 {
                    self.param.set(&mut d, self.nominal * (1.0 + r))?;
                }
                Ok(d)
            })
            .collect()
    }
}

/// `desc` with the structural damping a vibration test measured: the `damping_ratio` of its
/// last flexible link (the one the test's gauges read) chosen so that the model's first mode at
/// the test's joint angles `q_r` (rad, gravity's stiffness included) has the `measured` ratio.
/// The model's modal ratios are linear in the link's ratio, so one evaluation at ratio 1 gives
/// the factor; for a last link alone with the joints locked and no gravity the two ratios are
/// equal.
pub fn with_measured_damping(desc: &ChainDesc, measured: f64, q_r: &[f64]) -> Result<ChainDesc> {
    if !(measured.is_finite() && measured >= 0.0) {
        return Err(input(format!(
            "measured damping ratio must be finite and non-negative, got {measured}"
        )));
    }
    let last = desc
        .joints
        .iter()
        .rposition(|j| matches!(j.link, LinkDesc::Flexible(_)))
        .ok_or_else(|| input("the model has no flexible link to damp"))?;
    let set = |ratio: f64| {
        let mut d = desc.clone();
        if let LinkDesc::Flexible(f) = &mut d.joints[last].link {
            f.damping_ratio = ratio;
        }
        d
    };
    let unit = crate::Model::new(set(1.0));
    let mut ws = unit.workspace();
    let modes = unit
        .natural_modes(&mut ws, q_r, crate::GravityStiffness::Include)
        .map_err(|e| input(format!("the model's modes: {e}")))?;
    let per_unit = modes.damping_ratios.first().copied().unwrap_or(0.0);
    if !(per_unit.is_finite() && per_unit > 0.0) {
        return Err(input(format!(
            "the first mode of joint {}'s link is not damped by that link's structural damping",
            desc.joints[last].name
        )));
    }
    Ok(set(measured / per_unit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::file::load_model;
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

    #[test]
    fn sweeps_a_parameter() {
        let d = testbed();
        for spec in [
            "elbow.hinge.stiffness=±20%",
            "hinge.stiffness = +-20 %",
            "hinge.stiffness=+/-20%",
        ] {
            let s = Sweep::parse(&d, spec).unwrap_or_else(|e| panic!("{spec}: {e}"));
            assert_eq!(s.name, "elbow.hinge.stiffness");
            assert_eq!(s.nominal, 672.0);
            assert_eq!(s.relative, [-0.2, -0.1, 0.0, 0.1, 0.2]);
            let models = s.models(&d).unwrap();
            let got: Vec<f64> = models.iter().map(|m| s.param.get(m)).collect();
            let want = s.values();
            assert!(got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-12));
            assert!((want[0] - 537.6).abs() < 1e-9 && (want[4] - 806.4).abs() < 1e-9);
            assert_eq!(models[2], d);
        }
        for bad in [
            "elbow.hinge.stiffness",
            "elbow.hinge.stiffnes=±20%",
            "elbow.hinge.stiffness=20%",
            "elbow.hinge.stiffness=±20",
            "elbow.hinge.stiffness=±x%",
            "elbow.hinge.stiffness=±0%",
            "elbow.hinge.stiffness=±100%",
            "elbow.hinge.stiffness=±nan%",
            "elbow.elements=±10%",
        ] {
            let e = Sweep::parse(&d, bad).expect_err(bad);
            assert!(e.0.contains("elbow.") || e.0.contains(bad), "{bad}: {e}");
        }
    }
}

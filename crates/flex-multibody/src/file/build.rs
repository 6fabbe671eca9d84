//! From the raw model file to a validated [`ChainDesc`]: every value checked, defaults filled
//! in, degrees turned into radians, derived quantities (EI, ρA, body inertias) computed.

use std::f64::consts::PI;

use super::limits::{at_most, MAX_ATTACHMENTS, MAX_ELASTIC_COORDINATES, MAX_ELEMENTS, MAX_JOINTS};
use super::raw::{Gravity, RawAttachment, RawHinge, RawJoint, RawLink, RawModel};
use super::source::{KeyPath, Source};
use super::FileError;
use crate::desc::{
    BodyDesc, ChainDesc, FlexLinkDesc, HingeDesc, JointDesc, LinkDesc, RigidLinkDesc, Site,
};

/// Gravitational acceleration used by `gravity = true`, m/s² (the value of the benchmarks).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Largest |direction·bending| accepted after normalising: the two are meant to be exactly
/// perpendicular, so only decimal round-off of the written components is tolerated.
const PERPENDICULAR_TOL: f64 = 1e-9;

/// Relative asymmetry |I_ij − I_ji| / max|I| accepted in a written inertia tensor (round-off of
/// decimal input; the tensor is then symmetrised exactly).
const SYMMETRY_TOL: f64 = 1e-9;

/// Relative negative eigenvalue λ_min / max|I| accepted in a written inertia tensor: a singular
/// tensor (a rod, a point) computes eigenvalues of about −ε·max|I|.
const PSD_TOL: f64 = 1e-12;

type Result<T> = std::result::Result<T, FileError>;

pub(super) fn chain(src: &Source, raw: RawModel) -> Result<ChainDesc> {
    let root = KeyPath::root();
    let name = match raw.name {
        Some(n) => Some(non_empty(src, &root.key("name"), n)?),
        None => None,
    };
    let gravity = match raw.gravity {
        None | Some(Gravity::Flag(false)) => [0.0; 3],
        Some(Gravity::Flag(true)) => [0.0, 0.0, -STANDARD_GRAVITY],
        Some(Gravity::Vector(g)) => src.vector(&root.key("gravity"), g, "m/s²")?,
    };
    match (raw.urdf, raw.links) {
        (Some(urdf), links) => {
            if raw.joint.is_some() {
                return Err(src.error(
                    &root.key("joint"),
                    "a model with `urdf` takes its joints from the URDF file: make its links flexible with [links.<link name>] tables instead of [[joint]]",
                ));
            }
            let urdf_key = root.key("urdf");
            let urdf = non_empty(src, &urdf_key, urdf)?;
            let (robot, joints) = super::urdf::joints(
                src,
                &urdf_key,
                &urdf,
                &root.key("links"),
                links.unwrap_or_default(),
            )?;
            return Ok(ChainDesc {
                name: name.unwrap_or(robot),
                gravity,
                joints,
            });
        }
        (None, Some(_)) => {
            return Err(src.error(
                &root.key("links"),
                "[links.<name>] tables replace links of a URDF file: give `urdf = \"<file>.urdf\"` too, or write the links in [[joint]] tables",
            ))
        }
        (None, None) => {}
    }
    let name = name.unwrap_or_else(|| {
        src.path()
            .file_stem()
            .map_or_else(|| "model".to_owned(), |s| s.to_string_lossy().into_owned())
    });
    let raw_joints = raw.joint.unwrap_or_default();
    if raw_joints.is_empty() {
        return Err(src.error(
            &root.key("joint"),
            "a model needs at least one [[joint]] table (joints in chain order, base to tip)",
        ));
    }
    at_most(
        src,
        &root.key("joint").index(MAX_JOINTS),
        raw_joints.len(),
        MAX_JOINTS,
        "joints",
    )?;
    let mut joints: Vec<JointDesc> = Vec::with_capacity(raw_joints.len());
    let mut elastic = 0;
    for (i, rj) in raw_joints.into_iter().enumerate() {
        let key = root.key("joint").index(i);
        let j = joint(src, &key, rj)?;
        if let LinkDesc::Flexible(f) = &j.link {
            elastic += 2 * f.elements + usize::from(f.hinge.is_some());
            at_most(
                src,
                &key.key("link").key("elements"),
                elastic,
                MAX_ELASTIC_COORDINATES,
                "elastic coordinates in the whole model (two per element, one per hinge)",
            )?;
        }
        if let Some(first) = joints.iter().position(|o| o.name == j.name) {
            return Err(src.error(
                &key.key("name"),
                format!(
                    "duplicate joint name \"{}\" (joint[{first}] has it); joint names must be unique",
                    j.name
                ),
            ));
        }
        joints.push(j);
    }
    Ok(ChainDesc {
        name,
        gravity,
        joints,
    })
}

/// Keys of a rigid link table.
const RIGID_KEYS: &[&str] = &[
    "type",
    "length",
    "direction",
    "mass",
    "com",
    "inertia",
    "attachment",
];

/// Keys of a flexible link table.
const FLEX_KEYS: &[&str] = &[
    "type",
    "length",
    "direction",
    "bending",
    "elements",
    "modes",
    "damping_ratio",
    "ei",
    "youngs_modulus",
    "width",
    "thickness",
    "mass",
    "density",
    "hinge",
    "attachment",
];

/// Keys of an attachment table of type `kind`.
fn attachment_keys(kind: &str) -> Option<&'static [&'static str]> {
    match kind {
        "sphere" => Some(&[
            "name", "type", "site", "offset", "mass", "density", "diameter",
        ]),
        "cylinder" => Some(&[
            "name", "type", "site", "offset", "mass", "density", "diameter", "height", "axis",
        ]),
        "point" | "body" => Some(&["name", "type", "site", "offset", "mass", "inertia"]),
        _ => None,
    }
}

/// For an unknown key at `key`: the keys allowed in its table when that table is a link or an
/// attachment whose `type` is known (the raw structs accept the union over all types).
pub(super) fn allowed_keys(src: &Source, key: &KeyPath) -> Option<Vec<&'static str>> {
    let (table, _) = key.split_key()?;
    let kind = src.string_at(&table.key("type"))?;
    let table_key = |p: &KeyPath, name: &str| p.split_key().is_some_and(|(_, k)| k == name);
    if table_key(&table, "link") {
        match kind {
            "rigid" => Some(RIGID_KEYS.to_vec()),
            "flexible" => Some(FLEX_KEYS.to_vec()),
            _ => None,
        }
    } else if table
        .split_index()
        .is_some_and(|(list, _)| table_key(&list, "attachment"))
    {
        attachment_keys(kind).map(<[_]>::to_vec)
    } else {
        None
    }
}

fn non_empty(src: &Source, key: &KeyPath, s: String) -> Result<String> {
    if s.trim().is_empty() {
        Err(src.error(key, "must not be empty"))
    } else {
        Ok(s)
    }
}

fn joint(src: &Source, key: &KeyPath, rj: RawJoint) -> Result<JointDesc> {
    let name = src.required(rj.name, &key.key("name"), "unique joint name")?;
    let name = non_empty(src, &key.key("name"), name)?;
    let axis_key = key.key("axis");
    let axis = src.required(
        rj.axis,
        &axis_key,
        "rotation axis in the parent link's tip frame",
    )?;
    let axis = src.direction(&axis_key, axis)?;
    let origin = src.vector(&key.key("origin"), rj.origin.unwrap_or([0.0; 3]), "m")?;
    let limits = match rj.limits {
        None => None,
        Some([lo, hi]) => {
            let lk = key.key("limits");
            src.finite(&lk.index(0), lo, "degrees")?;
            src.finite(&lk.index(1), hi, "degrees")?;
            if lo >= hi {
                return Err(src.error(
                    &lk,
                    format!("must be [min, max] in degrees with min < max, got [{lo}, {hi}]"),
                ));
            }
            Some((lo.to_radians(), hi.to_radians()))
        }
    };
    let link_key = key.key("link");
    let rl = src.required(
        rj.link,
        &link_key,
        "the link this joint drives, a table with type = \"rigid\" or \"flexible\"",
    )?;
    Ok(JointDesc {
        name,
        origin,
        axis,
        limits,
        link: link(src, &link_key, rl)?,
    })
}

/// Rejects the keys in `given` that are present but not in `allowed` for a table of `kind`.
fn only_keys(
    src: &Source,
    key: &KeyPath,
    kind: &str,
    given: &[(&str, bool)],
    allowed: &[&str],
) -> Result<()> {
    match given
        .iter()
        .find(|(name, present)| *present && !allowed.contains(name))
    {
        Some((name, _)) => Err(src.error(
            &key.key(name),
            format!(
                "`{name}` is not a key of {kind}; allowed keys: {}",
                allowed.join(", ")
            ),
        )),
        None => Ok(()),
    }
}

pub(super) fn link(src: &Source, key: &KeyPath, rl: RawLink) -> Result<LinkDesc> {
    let kind = src.required(
        rl.kind.clone(),
        &key.key("type"),
        "\"rigid\" or \"flexible\"",
    )?;
    let given = [
        ("type", true),
        ("length", rl.length.is_some()),
        ("direction", rl.direction.is_some()),
        ("mass", rl.mass.is_some()),
        ("com", rl.com.is_some()),
        ("inertia", rl.inertia.is_some()),
        ("bending", rl.bending.is_some()),
        ("elements", rl.elements.is_some()),
        ("modes", rl.modes.is_some()),
        ("damping_ratio", rl.damping_ratio.is_some()),
        ("ei", rl.ei.is_some()),
        ("youngs_modulus", rl.youngs_modulus.is_some()),
        ("width", rl.width.is_some()),
        ("thickness", rl.thickness.is_some()),
        ("density", rl.density.is_some()),
        ("hinge", rl.hinge.is_some()),
        ("attachment", rl.attachment.is_some()),
    ];
    match kind.as_str() {
        "rigid" => {
            only_keys(src, key, "a rigid link", &given, RIGID_KEYS)?;
            rigid(src, key, rl).map(LinkDesc::Rigid)
        }
        "flexible" => {
            only_keys(src, key, "a flexible link", &given, FLEX_KEYS)?;
            flexible(src, key, rl).map(LinkDesc::Flexible)
        }
        other => Err(src.error(
            &key.key("type"),
            format!("must be \"rigid\" or \"flexible\", got \"{other}\""),
        )),
    }
}

fn rigid(src: &Source, key: &KeyPath, rl: RawLink) -> Result<RigidLinkDesc> {
    let length = src.required(rl.length, &key.key("length"), "m > 0")?;
    let length = src.positive(&key.key("length"), length, "m")?;
    let direction = src.direction(
        &key.key("direction"),
        rl.direction.unwrap_or([1.0, 0.0, 0.0]),
    )?;
    let mass = src.required(rl.mass, &key.key("mass"), "kg > 0")?;
    let mass = src.positive(&key.key("mass"), mass, "kg")?;
    let com = match rl.com {
        Some(c) => src.vector(&key.key("com"), c, "m")?,
        None => direction.map(|d| 0.5 * length * d),
    };
    let inertia = match rl.inertia {
        Some(i) => inertia_tensor(src, &key.key("inertia"), i)?,
        // Uniform slender rod: m L²/12 about every axis through the centre perpendicular to
        // the rod, nothing about the rod.
        None => {
            let it = src.finite(
                &key.key("mass"),
                mass * length * length / 12.0,
                "kg·m² (the rod inertia m·length²/12 it implies)",
            )?;
            outer_blend(it, 0.0, direction)
        }
    };
    let bodies = attachments(src, key, rl.attachment.unwrap_or_default(), direction)?;
    Ok(RigidLinkDesc {
        length,
        direction,
        mass,
        com,
        inertia,
        bodies,
    })
}

fn flexible(src: &Source, key: &KeyPath, rl: RawLink) -> Result<FlexLinkDesc> {
    let length = src.required(rl.length, &key.key("length"), "beam length, m > 0")?;
    let length = src.positive(&key.key("length"), length, "m")?;
    let direction = src.direction(
        &key.key("direction"),
        rl.direction.unwrap_or([1.0, 0.0, 0.0]),
    )?;
    let bkey = key.key("bending");
    let bending = src.required(
        rl.bending,
        &bkey,
        "unit bending direction in the body frame, perpendicular to direction",
    )?;
    let bending = src.direction(&bkey, bending)?;
    let dot = dot(direction, bending);
    if dot.abs() > PERPENDICULAR_TOL {
        return Err(src.error(
            &bkey,
            format!(
                "must be perpendicular to the link direction {direction:?}, but |direction·bending| = {} (> {PERPENDICULAR_TOL:e})",
                dot.abs()
            ),
        ));
    }
    let elements = rl.elements.unwrap_or(1);
    if elements < 1 {
        return Err(src.error(
            &key.key("elements"),
            format!("must be an integer ≥ 1 (number of beam elements), got {elements}"),
        ));
    }
    at_most(
        src,
        &key.key("elements"),
        elements,
        MAX_ELEMENTS,
        "beam elements per link",
    )?;
    let modes = match rl.modes {
        None => None,
        Some(k) if (1..=2 * elements).contains(&k) => Some(k),
        Some(k) => {
            return Err(src.error(
                &key.key("modes"),
                format!(
                    "must be an integer from 1 to {} (modes kept of the beam's {} finite-element coordinates, 2 per element), got {k}",
                    2 * elements,
                    2 * elements
                ),
            ))
        }
    };
    let damping_ratio = match rl.damping_ratio {
        None => 0.0,
        Some(z) => src.non_negative(&key.key("damping_ratio"), z, "")?,
    };
    let section = |name: &str, v: Option<f64>, need: &str| -> Result<f64> {
        let k = key.key(name);
        let v = src.required(v, &k, &format!("section {name}, m > 0, needed with {need}"))?;
        src.positive(&k, v, "m")
    };
    let ei = match (rl.ei, rl.youngs_modulus) {
        (Some(_), Some(_)) => {
            return Err(src.error(
                &key.key("youngs_modulus"),
                "give the bending stiffness one way: either ei, or youngs_modulus with width and thickness, not both",
            ))
        }
        (Some(ei), None) => src.positive(&key.key("ei"), ei, "N·m²")?,
        (None, Some(e)) => {
            let e = src.positive(&key.key("youngs_modulus"), e, "Pa")?;
            let w = section("width", rl.width, "youngs_modulus")?;
            let t = section("thickness", rl.thickness, "youngs_modulus")?;
            // Rectangular section bending along its thickness.
            src.positive(
                &key.key("youngs_modulus"),
                e * w * t.powi(3) / 12.0,
                "N·m² (the EI = youngs_modulus·width·thickness³/12 it implies)",
            )?
        }
        (None, None) => {
            return Err(src.missing(
                &key.key("ei"),
                "bending stiffness: give ei (N·m²), or youngs_modulus (Pa) with width and thickness (m)",
            ))
        }
    };
    let mass_per_length = match (rl.mass, rl.density) {
        (Some(_), Some(_)) => {
            return Err(src.error(
                &key.key("density"),
                "give the beam's mass one way: either mass, or density with width and thickness, not both",
            ))
        }
        (Some(m), None) => src.positive(
            &key.key("mass"),
            src.positive(&key.key("mass"), m, "kg")? / length,
            "kg/m (the mass per length mass/length it implies)",
        )?,
        (None, Some(rho)) => {
            let rho = src.positive(&key.key("density"), rho, "kg/m³")?;
            let w = section("width", rl.width, "density")?;
            let t = section("thickness", rl.thickness, "density")?;
            src.positive(
                &key.key("density"),
                rho * w * t,
                "kg/m (the mass per length density·width·thickness it implies)",
            )?
        }
        (None, None) => {
            return Err(src.missing(
                &key.key("mass"),
                "beam mass: give mass (kg), or density (kg/m³) with width and thickness (m)",
            ))
        }
    };
    if rl.youngs_modulus.is_none() && rl.density.is_none() {
        for (name, v) in [("width", rl.width), ("thickness", rl.thickness)] {
            if v.is_some() {
                return Err(src.error(
                    &key.key(name),
                    format!("`{name}` is used only with youngs_modulus or density; ei and mass are given"),
                ));
            }
        }
    }
    let hinge = match rl.hinge {
        Some(h) => Some(hinge(src, &key.key("hinge"), h, direction, bending)?),
        None => None,
    };
    let bodies = attachments(src, key, rl.attachment.unwrap_or_default(), direction)?;
    let link = FlexLinkDesc {
        length,
        direction,
        bending,
        ei,
        mass_per_length,
        elements,
        modes,
        damping_ratio,
        hinge,
        bodies,
    };
    // The model solves the link's finite-element eigenproblem for its modes and its damping:
    // a failure there (non-finite matrices from extreme values) is this file's error.
    crate::reduction::check_link(&link).map_err(|(name, e)| {
        src.error(
            &key.key(name),
            format!("the link's finite-element eigenproblem has no solution: {e}"),
        )
    })?;
    Ok(link)
}

fn hinge(
    src: &Source,
    key: &KeyPath,
    rh: RawHinge,
    direction: [f64; 3],
    bending: [f64; 3],
) -> Result<HingeDesc> {
    let k = key.key("stiffness");
    let stiffness = src.required(rh.stiffness, &k, "torsional stiffness, N·m/rad > 0")?;
    let stiffness = src.positive(&k, stiffness, "N·m/rad")?;
    let k = key.key("inertia");
    let inertia = src.required(
        rh.inertia,
        &k,
        "a hinge needs its rotational inertia about the hinge axis, kg·m² > 0",
    )?;
    let inertia = src.positive(&k, inertia, "kg·m²")?;
    let radius = src.non_negative(&key.key("radius"), rh.radius.unwrap_or(0.0), "m")?;
    let axis = src.direction(
        &key.key("axis"),
        rh.axis.unwrap_or_else(|| cross(direction, bending)),
    )?;
    Ok(HingeDesc {
        stiffness,
        inertia,
        radius,
        axis,
    })
}

fn attachments(
    src: &Source,
    link_key: &KeyPath,
    list: Vec<RawAttachment>,
    link_direction: [f64; 3],
) -> Result<Vec<BodyDesc>> {
    at_most(
        src,
        &link_key.key("attachment").index(MAX_ATTACHMENTS),
        list.len(),
        MAX_ATTACHMENTS,
        "attachments per link",
    )?;
    list.into_iter()
        .enumerate()
        .map(|(i, a)| attachment(src, &link_key.key("attachment").index(i), a, link_direction))
        .collect()
}

fn attachment(
    src: &Source,
    key: &KeyPath,
    ra: RawAttachment,
    link_direction: [f64; 3],
) -> Result<BodyDesc> {
    let name = src.required(ra.name, &key.key("name"), "name for messages")?;
    let name = non_empty(src, &key.key("name"), name)?;
    let kind = src.required(
        ra.kind.clone(),
        &key.key("type"),
        "\"sphere\", \"cylinder\", \"point\" or \"body\"",
    )?;
    let site = match ra.site.as_deref() {
        None | Some("tip") => Site::Tip,
        Some("root") => Site::Root,
        Some(other) => {
            return Err(src.error(
                &key.key("site"),
                format!("must be \"tip\" or \"root\", got \"{other}\""),
            ))
        }
    };
    let com = src.vector(&key.key("offset"), ra.offset.unwrap_or([0.0; 3]), "m")?;
    let given = [
        ("name", true),
        ("type", true),
        ("site", ra.site.is_some()),
        ("offset", ra.offset.is_some()),
        ("mass", ra.mass.is_some()),
        ("density", ra.density.is_some()),
        ("diameter", ra.diameter.is_some()),
        ("height", ra.height.is_some()),
        ("axis", ra.axis.is_some()),
        ("inertia", ra.inertia.is_some()),
    ];
    let Some(allowed) = attachment_keys(&kind) else {
        return Err(src.error(
            &key.key("type"),
            format!("must be \"sphere\", \"cylinder\", \"point\" or \"body\", got \"{kind}\""),
        ));
    };
    only_keys(src, key, &format!("a {kind} attachment"), &given, allowed)?;
    let positive = |name: &str, v: Option<f64>, unit: &str, what: &str| -> Result<f64> {
        let k = key.key(name);
        let v = src.required(v, &k, what)?;
        src.positive(&k, v, unit)
    };
    // Mass from `mass` or, for solids, from `density` and the volume.
    let solid_mass = |volume: f64| -> Result<f64> {
        match (ra.mass, ra.density) {
            (Some(_), Some(_)) => Err(src.error(
                &key.key("density"),
                "give the mass one way: either mass or density, not both",
            )),
            (Some(m), None) => src.positive(&key.key("mass"), m, "kg"),
            (None, Some(rho)) => {
                let rho = src.positive(&key.key("density"), rho, "kg/m³")?;
                src.positive(
                    &key.key("density"),
                    rho * volume,
                    "kg (the mass density·volume it implies)",
                )
            }
            (None, None) => Err(src.missing(&key.key("mass"), "give mass (kg) or density (kg/m³)")),
        }
    };
    let (mass, inertia) = match kind.as_str() {
        "sphere" => {
            let d = positive("diameter", ra.diameter, "m", "sphere diameter, m > 0")?;
            let r = 0.5 * d;
            let mass = solid_mass(PI * d.powi(3) / 6.0)?;
            let i = 0.4 * mass * r * r;
            (mass, outer_blend(i, i, [1.0, 0.0, 0.0]))
        }
        "cylinder" => {
            let d = positive("diameter", ra.diameter, "m", "cylinder diameter, m > 0")?;
            let h = positive("height", ra.height, "m", "cylinder height, m > 0")?;
            let axis = src.direction(&key.key("axis"), ra.axis.unwrap_or(link_direction))?;
            let r = 0.5 * d;
            let mass = solid_mass(PI * r * r * h)?;
            let axial = 0.5 * mass * r * r;
            let transverse = mass * (3.0 * r * r + h * h) / 12.0;
            (mass, outer_blend(transverse, axial, axis))
        }
        "point" => {
            let mass = positive("mass", ra.mass, "kg", "kg > 0")?;
            let ik = key.key("inertia");
            let inertia = match &ra.inertia {
                None => [[0.0; 3]; 3],
                Some(v) => {
                    let p = numbers3(v).ok_or_else(|| {
                        src.error(
                            &ik,
                            format!("must be [Ixx, Iyy, Izz], principal moments in kg·m² about the site axes, for a point attachment, got {v}"),
                        )
                    })?;
                    let mut t = [[0.0; 3]; 3];
                    for (i, &x) in p.iter().enumerate() {
                        t[i][i] = src.non_negative(&ik.index(i), x, "kg·m²")?;
                    }
                    t
                }
            };
            (mass, inertia)
        }
        // "body": `attachment_keys` admitted no other type.
        _ => {
            let mass = positive("mass", ra.mass, "kg", "kg > 0")?;
            let ik = key.key("inertia");
            let v = src.required(
                ra.inertia.as_ref(),
                &ik,
                "full 3×3 inertia tensor about the centre of mass in the site frame, kg·m²",
            )?;
            let rows = v
                .as_array()
                .filter(|rows| rows.len() == 3)
                .and_then(|rows| {
                    let r: Option<Vec<[f64; 3]>> = rows.iter().map(numbers3).collect();
                    r
                })
                .ok_or_else(|| {
                    src.error(
                        &ik,
                        format!("must be a 3×3 array [[Ixx, Ixy, Ixz], [Iyx, Iyy, Iyz], [Izx, Izy, Izz]] in kg·m² for a body attachment, got {v}"),
                    )
                })?;
            (mass, inertia_tensor(src, &ik, [rows[0], rows[1], rows[2]])?)
        }
    };
    // Huge but finite inputs can overflow in m·r².
    if inertia.iter().flatten().any(|x| !x.is_finite()) {
        return Err(src.error(
            key,
            "the implied inertia tensor is not finite (mass or size too large)",
        ));
    }
    Ok(BodyDesc {
        name,
        site,
        mass,
        com,
        inertia,
    })
}

/// `[a, b, c]` of TOML numbers (integers allowed).
fn numbers3(v: &toml::Value) -> Option<[f64; 3]> {
    let a = v.as_array().filter(|a| a.len() == 3)?;
    let num = |x: &toml::Value| match x {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    Some([num(&a[0])?, num(&a[1])?, num(&a[2])?])
}

/// A written inertia tensor, checked finite, symmetric and positive semi-definite, symmetrised.
fn inertia_tensor(src: &Source, key: &KeyPath, m: [[f64; 3]; 3]) -> Result<[[f64; 3]; 3]> {
    for (i, row) in m.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            src.finite(&key.index(i).index(j), x, "kg·m²")?;
        }
    }
    let scale = m.iter().flatten().fold(0.0_f64, |s, x| s.max(x.abs()));
    let mut sym = m;
    for i in 0..3 {
        for j in (i + 1)..3 {
            if (m[i][j] - m[j][i]).abs() > SYMMETRY_TOL * scale {
                return Err(src.error(
                    key,
                    format!(
                        "must be symmetric, but [{i}][{j}] = {} and [{j}][{i}] = {}",
                        m[i][j], m[j][i]
                    ),
                ));
            }
            let avg = 0.5 * (m[i][j] + m[j][i]);
            sym[i][j] = avg;
            sym[j][i] = avg;
        }
    }
    let mat = nalgebra::Matrix3::from_fn(|i, j| sym[i][j]);
    let min_eig = mat.symmetric_eigenvalues().min();
    if min_eig < -PSD_TOL * scale {
        return Err(src.error(
            key,
            format!("must be positive semi-definite (a physical inertia in kg·m²), but its smallest eigenvalue is {min_eig}"),
        ));
    }
    Ok(sym)
}

/// `transverse·(I − a aᵀ) + axial·a aᵀ` for a unit axis `a`: the inertia of a body symmetric
/// about `a`.
fn outer_blend(transverse: f64, axial: f64, a: [f64; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let delta = if i == j { 1.0 } else { 0.0 };
            t[i][j] = transverse * (delta - a[i] * a[j]) + axial * a[i] * a[j];
        }
    }
    t
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

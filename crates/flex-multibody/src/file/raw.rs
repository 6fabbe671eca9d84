//! The model file as written: serde structs that reject unknown keys and wrong types. Every
//! key is optional here so that a missing one is reported by the checks in `build`, which know
//! its table and what it holds. Link and attachment tables carry the union of the keys of all
//! their types; `build` rejects keys that do not belong to the given type.

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

/// Top level of a model file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub name: Option<String>,
    pub gravity: Option<Gravity>,
    pub joint: Option<Vec<RawJoint>>,
    /// A URDF file (relative to the model file) giving the joints and rigid links.
    pub urdf: Option<String>,
    /// `[links.<URDF link name>]`: link tables replacing the URDF's links.
    pub links: Option<std::collections::BTreeMap<String, RawLink>>,
}

/// `gravity = true | false | [gx, gy, gz]`.
#[derive(Debug)]
pub(super) enum Gravity {
    Flag(bool),
    Vector([f64; 3]),
}

impl<'de> Deserialize<'de> for Gravity {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Gravity;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("true, false or an array [gx, gy, gz] in m/s²")
            }
            fn visit_bool<E: de::Error>(self, b: bool) -> Result<Gravity, E> {
                Ok(Gravity::Flag(b))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Gravity, A::Error> {
                let mut g = [0.0; 3];
                for (i, gi) in g.iter_mut().enumerate() {
                    *gi = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Gravity::Vector(g))
            }
        }
        d.deserialize_any(V)
    }
}

/// One `[[joint]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawJoint {
    pub name: Option<String>,
    pub axis: Option<[f64; 3]>,
    pub origin: Option<[f64; 3]>,
    pub limits: Option<[f64; 2]>,
    pub link: Option<RawLink>,
}

/// A `[joint.link]` table, rigid or flexible.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLink {
    #[serde(rename = "type")]
    pub kind: Option<String>,
    pub length: Option<f64>,
    pub direction: Option<[f64; 3]>,
    pub mass: Option<f64>,
    // rigid only
    pub com: Option<[f64; 3]>,
    pub inertia: Option<[[f64; 3]; 3]>,
    // flexible only
    pub bending: Option<[f64; 3]>,
    pub elements: Option<usize>,
    pub modes: Option<usize>,
    pub damping_ratio: Option<f64>,
    pub ei: Option<f64>,
    pub youngs_modulus: Option<f64>,
    pub width: Option<f64>,
    pub thickness: Option<f64>,
    pub density: Option<f64>,
    pub hinge: Option<RawHinge>,
    // both
    pub attachment: Option<Vec<RawAttachment>>,
}

/// A `[joint.link.hinge]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawHinge {
    pub stiffness: Option<f64>,
    pub inertia: Option<f64>,
    pub radius: Option<f64>,
    pub axis: Option<[f64; 3]>,
}

/// A `[[joint.link.attachment]]` table of any body type.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAttachment {
    pub name: Option<String>,
    #[serde(rename = "type")]
    pub kind: Option<String>,
    pub site: Option<String>,
    pub offset: Option<[f64; 3]>,
    pub mass: Option<f64>,
    pub density: Option<f64>,
    pub diameter: Option<f64>,
    pub height: Option<f64>,
    pub axis: Option<[f64; 3]>,
    /// `[Ixx, Iyy, Izz]` for a point, a 3×3 array for a body; its shape depends on the type,
    /// so `build` reads it.
    pub inertia: Option<toml::Value>,
}

//! Writes a [`ChainDesc`] as a model file (the format of `docs/model-format.md`) that loads
//! back to an equal description: `flex identify`'s `identified.toml`.
//!
//! Every value is written in the form the loader stores without conversion where one exists
//! (`ei`, a gravity vector, full inertia tensors, attachments as `type = "body"`). Two keys the
//! loader converts — the beam `mass` (divided by the length) and joint `limits` (degrees to
//! radians) — are written as the nearest decimal whose conversion returns the stored value
//! exactly, searching a few units in the last place around the direct inverse.

use flex_multibody::desc::{BodyDesc, ChainDesc, LinkDesc, Site};
use std::fmt::Write;

/// Shortest decimal that parses back to `x` (Rust's `{:?}` for f64 is round-trip exact and
/// always valid TOML for finite values).
fn num(x: f64) -> String {
    format!("{x:?}")
}

fn vec3(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

fn mat3(m: [[f64; 3]; 3]) -> String {
    format!("[{}, {}, {}]", vec3(m[0]), vec3(m[1]), vec3(m[2]))
}

fn next_up(x: f64, k: i64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        return x;
    }
    let bits = x.to_bits() as i64;
    f64::from_bits((bits + if x > 0.0 { k } else { -k }) as u64)
}

/// The value v near `guess` with `forward(v) == target`, or `guess` if none is within 16 ulps.
fn preimage(target: f64, guess: f64, forward: impl Fn(f64) -> f64) -> f64 {
    for d in 0..=16_i64 {
        for k in [d, -d] {
            let v = next_up(guess, k);
            if forward(v) == target {
                return v;
            }
        }
    }
    guess
}

fn body(out: &mut String, b: &BodyDesc) {
    let _ = writeln!(out, "\n[[joint.link.attachment]]");
    let _ = writeln!(out, "name = {}", toml_string(&b.name));
    let _ = writeln!(out, "type = \"body\"");
    let _ = writeln!(
        out,
        "site = \"{}\"",
        if b.site == Site::Tip { "tip" } else { "root" }
    );
    let _ = writeln!(
        out,
        "offset = {}             # m, centre of mass in the site frame",
        vec3(b.com)
    );
    let _ = writeln!(out, "mass = {}               # kg", num(b.mass));
    let _ = writeln!(
        out,
        "inertia = {}  # kg·m² about the centre of mass",
        mat3(b.inertia)
    );
}

fn toml_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(o, "\\u{:04X}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// The model file text for `desc`, headed by `comment` lines (each prefixed with `# `).
pub fn to_model_toml(desc: &ChainDesc, comment: &str) -> String {
    let mut out = String::new();
    for line in comment.lines() {
        let _ = writeln!(out, "# {line}");
    }
    let _ = writeln!(out, "name = {}", toml_string(&desc.name));
    let _ = writeln!(
        out,
        "gravity = {}      # m/s², inertial frame",
        vec3(desc.gravity)
    );
    for j in &desc.joints {
        let _ = writeln!(out, "\n[[joint]]");
        let _ = writeln!(out, "name = {}", toml_string(&j.name));
        let _ = writeln!(out, "axis = {}", vec3(j.axis));
        let _ = writeln!(out, "origin = {}       # m", vec3(j.origin));
        if let Some((lo, hi)) = j.limits {
            let lo_d = preimage(lo, lo.to_degrees(), f64::to_radians);
            let hi_d = preimage(hi, hi.to_degrees(), f64::to_radians);
            let _ = writeln!(out, "limits = [{}, {}]   # degrees", num(lo_d), num(hi_d));
        }
        let _ = writeln!(out, "\n[joint.link]");
        match &j.link {
            LinkDesc::Rigid(r) => {
                let _ = writeln!(out, "type = \"rigid\"");
                let _ = writeln!(out, "length = {}         # m", num(r.length));
                let _ = writeln!(out, "direction = {}", vec3(r.direction));
                let _ = writeln!(out, "mass = {}           # kg", num(r.mass));
                let _ = writeln!(out, "com = {}            # m", vec3(r.com));
                let _ = writeln!(
                    out,
                    "inertia = {}  # kg·m² about the centre of mass",
                    mat3(r.inertia)
                );
                for b in &r.bodies {
                    body(&mut out, b);
                }
            }
            LinkDesc::Flexible(f) => {
                let mass = preimage(f.mass_per_length, f.mass_per_length * f.length, |m| {
                    m / f.length
                });
                let _ = writeln!(out, "type = \"flexible\"");
                let _ = writeln!(out, "length = {}         # m", num(f.length));
                let _ = writeln!(out, "direction = {}", vec3(f.direction));
                let _ = writeln!(out, "bending = {}", vec3(f.bending));
                let _ = writeln!(out, "elements = {}", f.elements);
                if let Some(k) = f.modes {
                    let _ = writeln!(out, "modes = {k}");
                }
                if f.damping_ratio != 0.0 {
                    let _ = writeln!(out, "damping_ratio = {}", num(f.damping_ratio));
                }
                let _ = writeln!(out, "ei = {}             # N·m²", num(f.ei));
                let _ = writeln!(out, "mass = {}           # kg", num(mass));
                if let Some(h) = &f.hinge {
                    let _ = writeln!(out, "\n[joint.link.hinge]");
                    let _ = writeln!(out, "stiffness = {}      # N·m/rad", num(h.stiffness));
                    let _ = writeln!(out, "inertia = {}        # kg·m²", num(h.inertia));
                    let _ = writeln!(out, "radius = {}         # m", num(h.radius));
                    let _ = writeln!(out, "axis = {}", vec3(h.axis));
                }
                for b in &f.bodies {
                    body(&mut out, b);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_multibody::file::{load_model, parse_model};
    use std::path::Path;

    /// Every benchmark model, written and read back, gives an equal description (exact
    /// equality of every f64).
    #[test]
    fn benchmark_models_round_trip() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let desc = load_model(&path).unwrap();
                let text = to_model_toml(&desc, "round trip");
                let back = parse_model(&text, Path::new("identified.toml")).unwrap();
                assert_eq!(back, desc, "{}\n{text}", path.display());
                n += 1;
            }
        }
        assert!(n >= 4);
    }

    /// A reduced, damped link round-trips too.
    #[test]
    fn modes_and_damping_round_trip() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml");
        let mut desc = load_model(&path).unwrap();
        if let LinkDesc::Flexible(f) = &mut desc.joints[1].link {
            f.elements = 6;
            f.modes = Some(3);
            f.damping_ratio = 0.0123;
        }
        let text = to_model_toml(&desc, "");
        assert!(text.contains("modes = 3") && text.contains("damping_ratio = 0.0123"));
        let back = parse_model(&text, Path::new("x.toml")).unwrap();
        assert_eq!(back, desc);
    }

    #[test]
    fn limits_and_odd_masses_round_trip() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml");
        let mut desc = load_model(&path).unwrap();
        desc.joints[0].limits = Some((-170.3_f64.to_radians(), 33.3_f64.to_radians()));
        if let LinkDesc::Flexible(f) = &mut desc.joints[1].link {
            f.mass_per_length = 0.1 + 0.2;
            f.length = 0.7;
        }
        let back = parse_model(&to_model_toml(&desc, ""), Path::new("x.toml")).unwrap();
        assert_eq!(back, desc);
    }
}

//! Model files: the benchmark models load with the numbers of docs/benchmarks.md,
//! every broken file under `tests/broken/models` fails with the file, line and key its
//! `.expected` sibling names, and no input makes the loader panic.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use flex_multibody::desc::{BodyDesc, ChainDesc, FlexLinkDesc, LinkDesc, RigidLinkDesc, Site};
use flex_multibody::file::{load_model, parse_model, FileError};

/// Round-off of sums and products of a few decimal inputs: a few ulps of numbers of order 1–100.
const TOL: f64 = 1e-12;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model(name: &str) -> ChainDesc {
    let path = root().join("models").join(format!("{name}.toml"));
    load_model(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn rigid(c: &ChainDesc, i: usize) -> &RigidLinkDesc {
    match &c.joints[i].link {
        LinkDesc::Rigid(r) => r,
        LinkDesc::Flexible(_) => panic!("joint {i} drives a flexible link"),
    }
}

fn flexible(c: &ChainDesc, i: usize) -> &FlexLinkDesc {
    match &c.joints[i].link {
        LinkDesc::Flexible(f) => f,
        LinkDesc::Rigid(_) => panic!("joint {i} drives a rigid link"),
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn assert_vec(a: [f64; 3], b: [f64; 3]) {
    for k in 0..3 {
        assert!(close(a[k], b[k], TOL), "{a:?} != {b:?}");
    }
}

fn assert_mat(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) {
    for i in 0..3 {
        for j in 0..3 {
            assert!(close(a[i][j], b[i][j], TOL), "{a:?} != {b:?}");
        }
    }
}

fn diag(d: [f64; 3]) -> [[f64; 3]; 3] {
    [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
}

/// A uniform slender rod of mass m and length l along x: m l²/12 about y and z.
fn rod_x(m: f64, l: f64) -> [[f64; 3]; 3] {
    let i = m * l * l / 12.0;
    diag([0.0, i, i])
}

fn point(b: &BodyDesc, name: &str, site: Site, mass: f64, izz: f64) {
    assert_eq!(b.name, name);
    assert_eq!(b.site, site);
    assert!(close(b.mass, mass, TOL));
    assert_vec(b.com, [0.0; 3]);
    assert_mat(b.inertia, diag([0.0, 0.0, izz]));
}

#[test]
fn remspatial_matches_benchmarks() {
    let c = model("remspatial");
    assert_eq!(c.name, "remspatial");
    assert_eq!(c.gravity, [0.0; 3]);
    assert!(close(c.total_mass(), 11.2, TOL), "{}", c.total_mass());
    assert!(close(c.total_length(), 1.03, TOL), "{}", c.total_length());
    let names: Vec<_> = c.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["shoulder", "elbow"]);
    assert_vec(c.joints[0].axis, [0.0, 0.0, 1.0]);
    assert_vec(c.joints[1].axis, [1.0, 0.0, 0.0]);
    for j in &c.joints {
        assert_vec(j.origin, [0.0; 3]);
        assert_eq!(j.limits, None);
    }

    let l1 = rigid(&c, 0);
    assert!(close(l1.length, 0.53, TOL) && close(l1.mass, 0.8, TOL));
    assert_vec(l1.direction, [1.0, 0.0, 0.0]);
    assert_vec(l1.com, [0.265, 0.0, 0.0]);
    assert_mat(l1.inertia, rod_x(0.8, 0.53));
    assert!(l1.bodies.is_empty());

    let l2 = flexible(&c, 1);
    assert!(close(l2.length, 0.5, TOL));
    assert_vec(l2.direction, [1.0, 0.0, 0.0]);
    assert_vec(l2.bending, [0.0, 1.0, 0.0]);
    assert!(close(l2.ei, 74.7, TOL));
    assert!(close(l2.mass_per_length * l2.length, 0.4, TOL));
    assert_eq!(l2.elements, 1);
    assert_eq!(l2.hinge, None);
    assert_eq!(l2.bodies.len(), 1);
    let p = &l2.bodies[0];
    assert_eq!((p.name.as_str(), p.site), ("payload", Site::Tip));
    assert!(close(p.mass, 10.0, TOL));
    assert_vec(p.com, [0.067, 0.0, 0.0]);
    // Solid sphere: 2/5 m r² about every axis, r = 0.067 m.
    let i = 0.4 * 10.0 * 0.067 * 0.067;
    assert!(close(i, 0.017956, TOL));
    assert_mat(p.inertia, diag([i, i, i]));
}

#[test]
fn remgravity_is_remspatial_with_gravity() {
    let s = model("remspatial");
    let g = model("remgravity");
    assert_eq!(g.name, "remgravity");
    assert_eq!(g.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(g.joints, s.joints);
}

#[test]
fn laura_sara_matches_benchmarks() {
    let c = model("laura-sara");
    assert_eq!(c.gravity, [0.0; 3]);
    let names: Vec<_> = c.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "laura1",
            "laura2",
            "sara_shoulder",
            "sara_elbow",
            "sara_wrist"
        ]
    );
    for j in &c.joints {
        assert_vec(j.axis, [0.0, 0.0, 1.0]);
        assert_vec(j.origin, [0.0; 3]);
    }
    // 2 × (1.6 beam) + 4.0 + 3.0 + 1.5 + 1.0 + 0.5 + 1.0 motor.
    assert!(close(c.total_mass(), 14.2, TOL), "{}", c.total_mass());
    assert!(close(c.total_length(), 2.7, TOL), "{}", c.total_length());
    for (i, body) in [(0, ("laura_elbow_motor", 4.0)), (1, ("sara_base", 3.0))] {
        let f = flexible(&c, i);
        assert!(close(f.length, 1.0, TOL) && close(f.ei, 150.0, TOL));
        assert!(close(f.mass_per_length, 1.6, TOL));
        assert_vec(f.bending, [0.0, 1.0, 0.0]);
        assert_eq!((f.elements, f.hinge.is_none()), (1, true));
        assert_eq!(f.bodies.len(), 1);
        point(&f.bodies[0], body.0, Site::Tip, body.1, 0.01);
    }
    for (i, (l, m)) in [(2, (0.3, 1.5)), (3, (0.3, 1.0)), (4, (0.1, 0.5))] {
        let r = rigid(&c, i);
        assert!(close(r.length, l, TOL) && close(r.mass, m, TOL));
        assert_vec(r.com, [l / 2.0, 0.0, 0.0]);
        assert_mat(r.inertia, rod_x(m, l));
    }
    let motor = &rigid(&c, 2).bodies;
    assert_eq!(motor.len(), 1);
    point(&motor[0], "sara_elbow_motor", Site::Tip, 1.0, 0.0);
    assert!(rigid(&c, 3).bodies.is_empty() && rigid(&c, 4).bodies.is_empty());
}

#[test]
fn testbed_matches_benchmarks() {
    let c = model("testbed");
    assert_eq!(c.gravity, [0.0, 0.0, -9.81]);
    assert_vec(c.joints[0].axis, [0.0, 0.0, 1.0]);
    assert_vec(c.joints[1].axis, [0.0, 0.0, 1.0]);

    let l1 = rigid(&c, 0);
    assert!(close(l1.length, 0.6, TOL) && close(l1.mass, 3.0, TOL));
    assert_mat(l1.inertia, rod_x(3.0, 0.6));
    assert_eq!(l1.bodies.len(), 1);
    point(&l1.bodies[0], "elbow_stator", Site::Tip, 8.0, 0.0);

    let b = flexible(&c, 1);
    assert!(close(b.length, 0.5, TOL));
    assert_vec(b.direction, [0.0, 0.0, 1.0]);
    assert_vec(b.bending, [0.0, 1.0, 0.0]);
    assert_eq!(b.elements, 1);
    // EI = E w t³/12 and ρA = ρ w t for the 6.35 × 50.8 mm aluminium section.
    let ei = 69e9 * 0.0508 * 0.00635_f64.powi(3) / 12.0;
    assert!(close(b.ei, ei, 1e-12 * ei));
    assert!(close(b.ei, 74.8, 0.05), "EI = {}", b.ei);
    let beam_mass = b.mass_per_length * b.length;
    assert!(close(beam_mass, 2700.0 * 0.0508 * 0.00635 * 0.5, TOL));
    assert!(close(beam_mass, 0.4355, 5e-5), "beam mass = {beam_mass}");

    let h = b.hinge.as_ref().expect("testbed has a hinge");
    assert!(close(h.stiffness, 672.0, TOL) && close(h.inertia, 0.05, TOL));
    assert_eq!(h.radius, 0.0);
    // Default axis direction × bending = z × y: the hinge turns the beam within its bending plane.
    assert_vec(h.axis, [-1.0, 0.0, 0.0]);

    assert_eq!(b.bodies.len(), 2);
    point(&b.bodies[0], "elbow_rotor", Site::Root, 0.5, 0.02);
    let p = &b.bodies[1];
    assert_eq!((p.name.as_str(), p.site), ("payload", Site::Tip));
    assert!(close(p.mass, 4.4, TOL));
    assert_vec(p.com, [0.0, 0.0, 0.0222]);
    // Solid cylinder about its z axis: ½ m r² axially, m (3r² + h²)/12 transversely.
    let (r, hh) = (0.0635, 0.0444);
    let axial = 0.5 * 4.4 * r * r;
    let transverse = 4.4 * (3.0 * r * r + hh * hh) / 12.0;
    assert_mat(p.inertia, diag([transverse, transverse, axial]));

    let m = 3.0 + 8.0 + beam_mass + 0.5 + 4.4;
    assert!(close(c.total_mass(), m, TOL), "{}", c.total_mass());
    assert!(close(c.total_length(), 1.1, TOL));
}

/// Each non-empty line of `<name>.expected` must occur in the message; a first line starting
/// with ':' must directly follow the file's path (so it pins the line and the key).
fn assert_expected(err: &FileError, file: &Path, expected_file: &Path) {
    let msg = err.to_string();
    let expected = std::fs::read_to_string(expected_file)
        .unwrap_or_else(|e| panic!("{}: {e}", expected_file.display()));
    let lines: Vec<&str> = expected.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "{} is empty", expected_file.display());
    for (i, line) in lines.iter().enumerate() {
        let want = if i == 0 && line.starts_with(':') {
            format!("{}{line}", file.display())
        } else {
            (*line).to_owned()
        };
        assert!(msg.contains(&want), "\n  got:  {msg}\n  want: {want}");
    }
    assert!(!msg.contains('\n'), "message spans lines: {msg}");
}

/// The `*.toml` files of a directory with their `.expected` siblings (each must have one).
fn broken_files(dir: &Path) -> Vec<(PathBuf, PathBuf)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let e = p.with_extension("expected");
            assert!(e.exists(), "{} has no .expected sibling", p.display());
            (p, e)
        })
        .collect()
}

#[test]
fn broken_models_name_file_line_and_key() {
    let files = broken_files(&root().join("tests/broken/models"));
    assert!(files.len() >= 15, "only {} broken models", files.len());
    for (file, expected) in &files {
        match load_model(file) {
            Ok(_) => panic!("{} loaded without error", file.display()),
            Err(e) => {
                assert_eq!(&e.path, file);
                assert_expected(&e, file, expected);
            }
        }
    }
}

#[test]
fn error_renders_on_one_line_with_optional_parts() {
    let mut e = FileError {
        path: PathBuf::from("models/x.toml"),
        line: Some(14),
        key: "joint[1].link.mass".into(),
        message: "must be a positive number of kg, got -0.4".into(),
    };
    assert_eq!(
        e.to_string(),
        "models/x.toml:14: joint[1].link.mass: must be a positive number of kg, got -0.4"
    );
    e.line = None;
    e.key.clear();
    assert_eq!(
        e.to_string(),
        "models/x.toml: must be a positive number of kg, got -0.4"
    );
}

const MINIMAL: &str = r#"
[[joint]]
name = "a"
axis = [0, 0, 2]

[joint.link]
type = "rigid"
length = 2.0
direction = [0, 3, 0]
mass = 1.5

[[joint]]
name = "b"
axis = [0, 0, 1]

[joint.link]
type = "flexible"
length = 1.0
bending = [0, 0, 5]
ei = 10.0
mass = 2.0

[joint.link.hinge]
stiffness = 100.0
inertia = 0.1

[[joint.link.attachment]]
name = "ball"
type = "sphere"
diameter = 0.2
density = 1000.0

[[joint.link.attachment]]
name = "drum"
type = "cylinder"
diameter = 0.2
height = 0.3
mass = 2.0
"#;

#[test]
fn defaults_and_normalisation() {
    let c = parse_model(MINIMAL, Path::new("some/dir/minimal.toml")).unwrap();
    assert_eq!(c.name, "minimal");
    assert_eq!(c.gravity, [0.0; 3]);
    assert_vec(c.joints[0].axis, [0.0, 0.0, 1.0]);
    assert_vec(c.joints[0].origin, [0.0; 3]);
    let a = rigid(&c, 0);
    assert_vec(a.direction, [0.0, 1.0, 0.0]);
    assert_vec(a.com, [0.0, 1.0, 0.0]);
    // Slender rod along y: 1.5·2²/12 = 0.5 about x and z.
    assert_mat(a.inertia, diag([0.5, 0.0, 0.5]));

    let b = flexible(&c, 1);
    assert_vec(b.direction, [1.0, 0.0, 0.0]);
    assert_vec(b.bending, [0.0, 0.0, 1.0]);
    assert_eq!(b.elements, 1);
    assert!(close(b.mass_per_length, 2.0, TOL));
    let h = b.hinge.as_ref().unwrap();
    assert_eq!(h.radius, 0.0);
    // x × z = −y.
    assert_vec(h.axis, [0.0, -1.0, 0.0]);

    let ball = &b.bodies[0];
    assert_eq!(ball.site, Site::Tip);
    let m = 1000.0 * PI * 0.2_f64.powi(3) / 6.0;
    assert!(close(ball.mass, m, TOL));
    let i = 0.4 * m * 0.01;
    assert_mat(ball.inertia, diag([i, i, i]));

    // Cylinder axis defaults to the link direction (x).
    let drum = &b.bodies[1];
    let axial = 0.5 * 2.0 * 0.01;
    let transverse = 2.0 * (3.0 * 0.01 + 0.09) / 12.0;
    assert_mat(drum.inertia, diag([axial, transverse, transverse]));
}

#[test]
fn inline_and_dotted_tables_read_like_standard_ones() {
    let standard = model("remspatial");
    let inline = r#"
name = "remspatial"
[[joint]]
name = "shoulder"
axis = [0, 0, 1]
link = { type = "rigid", length = 0.53, mass = 0.8 }
[[joint]]
name = "elbow"
axis = [1, 0, 0]
link.type = "flexible"
link.length = 0.5
link.bending = [0, 1, 0]
link.ei = 74.7
link.mass = 0.4
link.attachment = [{ name = "payload", type = "sphere", diameter = 0.134, mass = 10.0, offset = [0.067, 0, 0] }]
"#;
    let c = parse_model(inline, Path::new("inline.toml")).unwrap();
    assert_eq!(c, standard);

    // Errors inside inline and dotted tables still name their line and key.
    let bad = inline.replace("mass = 0.8", "mass = -0.8");
    let e = parse_model(&bad, Path::new("inline.toml")).unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (Some(6), "joint[0].link.mass"));
    let bad = inline.replace("link.ei = 74.7", "link.eye = 74.7");
    let e = parse_model(&bad, Path::new("inline.toml")).unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (Some(13), "joint[1].link.eye"));
}

#[test]
fn body_attachment_takes_a_full_tensor() {
    let text = MINIMAL.replace(
        "name = \"drum\"\ntype = \"cylinder\"\ndiameter = 0.2\nheight = 0.3",
        "name = \"drum\"\ntype = \"body\"\ninertia = [[2, 0.5, 0], [0.5, 1, 0], [0, 0, 1]]",
    );
    let c = parse_model(&text, Path::new("body.toml")).unwrap();
    let drum = &flexible(&c, 1).bodies[1];
    assert_mat(
        drum.inertia,
        [[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 1.0]],
    );
}

/// Garbage must give an error, never a panic: every prefix of a real model file (cut mid-key,
/// mid-string, mid-array), random bytes decoded lossily, and some hostile documents.
#[test]
fn garbage_never_panics() {
    let path = Path::new("garbage.toml");
    let text = std::fs::read_to_string(root().join("models/testbed.toml")).unwrap();
    let mut errors = 0;
    for cut in (0..text.len()).filter(|&i| text.is_char_boundary(i)) {
        if let Err(e) = parse_model(&text[..cut], path) {
            errors += 1;
            assert!(e.to_string().starts_with("garbage.toml"), "{e}");
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }
    // Most prefixes lack a required key or end inside a token; a few (cut just before an
    // optional key) are complete models.
    assert!(errors > text.len() / 2, "{errors} errors");
    assert!(parse_model(&text, path).is_ok());

    // A fixed-seed xorshift stream keeps the test reproducible without extra dependencies.
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..200 {
        let bytes: Vec<u8> = (0..64)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 32) as u8
            })
            .collect();
        assert!(parse_model(&String::from_utf8_lossy(&bytes), path).is_err());
    }
    let hostile = [
        "".to_owned(),
        "joint = 5".to_owned(),
        "[joint]\nname = 'a'".to_owned(),
        "joint = [1, 2]".to_owned(),
        format!("a = {}{}", "[".repeat(10_000), "]".repeat(10_000)),
        "[[joint]]\nname = \"a\"\naxis = [1e308, 1e308, 1e308]\nlink = { type = \"rigid\", length = 1e308, mass = 1e308 }".to_owned(),
        "[[joint]]\nname = \"a\"\naxis = [0, 0, 1]\nlink = { type = \"flexible\", length = 1e-300, bending = [0, 1, 0], ei = 1, mass = 1e308 }".to_owned(),
        "[[joint]]\nname = \"a\"\naxis = [0, 0, 1]\n[joint.link]\ntype = \"rigid\"\nlength = 1\nmass = 1\n[[joint.link.attachment]]\nname = \"p\"\ntype = \"body\"\nmass = 1\ninertia = [[1, 0], [0, 1], [0, 0, 1]]".to_owned(),
    ];
    for h in &hostile {
        let e = parse_model(h, path).unwrap_err();
        assert!(e.to_string().starts_with("garbage.toml"), "{e}");
    }
}

/// The `n`-th ```toml block of docs/model-format.md.
fn doc_block(n: usize) -> String {
    let doc = std::fs::read_to_string(root().join("docs/model-format.md")).unwrap();
    doc.split("```toml\n")
        .nth(n + 1)
        .and_then(|b| b.split("```").next())
        .expect("docs/model-format.md has the block")
        .to_owned()
}

#[test]
fn documented_full_example_loads() {
    let c = parse_model(&doc_block(0), Path::new("docs/example.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.name, "remspatial");
    // remspatial (11.2 kg) plus the 0.1 kg camera of the example.
    assert!(close(c.total_mass(), 11.3, TOL), "{}", c.total_mass());
    assert_eq!(c.joints[0].limits, Some((-PI, PI)));
    assert_vec(
        flexible(&c, 1).hinge.as_ref().unwrap().axis,
        [0.0, 0.0, 1.0],
    );
}

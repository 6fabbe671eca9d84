//! The validated description of a manipulator: plain data in SI units and radians.
//!
//! A description is what a model file says once it has been parsed and checked (see
//! [`crate::file`]); [`crate::Model::new`] turns it into the immutable model the dynamics use.
//! Every vector is expressed in the frame named in its doc comment. At joint angle zero and zero
//! deformation every frame of the chain is parallel to the inertial frame, so a user writes all
//! axes in one orientation.

/// A fixed-base serial chain of revolute joints, each driving one link.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainDesc {
    /// Model name (for messages and plots).
    pub name: String,
    /// Gravitational acceleration in the inertial frame, m/s² (zero when gravity is off; the
    /// benchmarks use (0, 0, −9.81)).
    pub gravity: [f64; 3],
    /// Joints in chain order, base to tip; joint i drives link i.
    pub joints: Vec<JointDesc>,
}

/// A revolute joint and the link it drives.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDesc {
    /// Unique joint name (task files refer to joints by it).
    pub name: String,
    /// Position of the joint axis in the parent link's tip frame (inertial frame for the first
    /// joint), m.
    pub origin: [f64; 3],
    /// Unit axis of rotation in the parent link's tip frame.
    pub axis: [f64; 3],
    /// Optional (min, max) joint angle, rad.
    pub limits: Option<(f64, f64)>,
    /// The link this joint drives.
    pub link: LinkDesc,
}

/// A link: rigid or flexible.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkDesc {
    Rigid(RigidLinkDesc),
    Flexible(FlexLinkDesc),
}

/// Where on a link a rigid attachment sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Site {
    /// In the link's root frame (the joint frame); rotates with the joint, not with any
    /// deformation of the link.
    Root,
    /// In the link's tip frame; for a flexible link it translates with the tip deflection and
    /// rotates with the tip slope.
    Tip,
}

/// A rigid body fixed to a link (a payload, a motor, a coupler).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyDesc {
    /// Name for messages.
    pub name: String,
    /// Root or tip of the link.
    pub site: Site,
    /// Mass, kg (≥ 0; zero only with a non-zero inertia).
    pub mass: f64,
    /// Centre of mass in the site's frame, m.
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass in the site's frame, kg·m² (symmetric, positive
    /// semi-definite).
    pub inertia: [[f64; 3]; 3],
}

/// A rigid link. Its body frame is the joint frame; its tip frame is the body frame translated
/// by `length · direction`.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidLinkDesc {
    /// Length from the joint axis to the tip, m (> 0).
    pub length: f64,
    /// Unit direction from joint to tip, in the body frame.
    pub direction: [f64; 3],
    /// Mass of the link itself, kg (> 0).
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass in the body frame, kg·m².
    pub inertia: [[f64; 3]; 3],
    /// Rigid bodies fixed to the link (root or tip; both are rigidly in the body frame).
    pub bodies: Vec<BodyDesc>,
}

/// A flexible link: an optional virtual hinge at `hinge.radius` along `direction`, then a uniform
/// Euler–Bernoulli beam of `elements` cubic Hermite elements, clamped at its root, bending along
/// `bending`. The link contributes its hinge's coordinate (if any) and the beam's: 2·elements
/// finite-element coordinates, or `modes` modal amplitudes.
#[derive(Debug, Clone, PartialEq)]
pub struct FlexLinkDesc {
    /// Length of the beam, m (> 0); the beam starts at the hinge (or at the joint without one).
    pub length: f64,
    /// Unit direction of the undeformed beam axis, in the body frame.
    pub direction: [f64; 3],
    /// Unit bending direction, perpendicular to `direction`, in the body frame.
    pub bending: [f64; 3],
    /// Bending stiffness EI, N·m² (> 0).
    pub ei: f64,
    /// Mass per unit length ρA, kg/m (> 0).
    pub mass_per_length: f64,
    /// Number of finite elements (≥ 1).
    pub elements: usize,
    /// Modal reduction (component mode synthesis): `Some(K)` keeps the first K modes of the
    /// beam's finite-element model — clamped at its root in the hinge frame (the joint frame
    /// without a hinge), carrying the link's tip attachments — as its K elastic coordinates;
    /// `None` keeps all 2·elements finite-element coordinates. 1 ≤ K ≤ 2·elements.
    pub modes: Option<usize>,
    /// Structural damping: the modal damping ratio ζ (dimensionless, ≥ 0) of every mode of the
    /// link — hinge and beam together, clamped at the joint, with its tip attachments, in the
    /// coordinates the link keeps; 0 for none.
    pub damping_ratio: f64,
    /// Optional virtual hinge at the beam root.
    pub hinge: Option<HingeDesc>,
    /// Rigid bodies fixed to the link's root frame or its (deflecting) tip frame.
    pub bodies: Vec<BodyDesc>,
}

/// A virtual hinge: an elastic rotational degree of freedom (torsional spring) whose rotation is
/// exact in the kinematics. It adds one elastic coordinate, ahead of the beam's.
#[derive(Debug, Clone, PartialEq)]
pub struct HingeDesc {
    /// Torsional stiffness, N·m/rad (> 0).
    pub stiffness: f64,
    /// Rotational inertia about the hinge axis, kg·m² (> 0; the hinge carries no mass).
    pub inertia: f64,
    /// Distance from the joint axis to the hinge along the link direction, m (≥ 0).
    pub radius: f64,
    /// Unit hinge axis in the body frame; the beams's bending plane rotates about it.
    pub axis: [f64; 3],
}

impl ChainDesc {
    /// Total mass of every body of the model, kg (the M of E = M L²/T²).
    pub fn total_mass(&self) -> f64 {
        self.joints
            .iter()
            .map(|j| match &j.link {
                LinkDesc::Rigid(r) => r.mass + r.bodies.iter().map(|b| b.mass).sum::<f64>(),
                LinkDesc::Flexible(f) => {
                    f.mass_per_length * f.length + f.bodies.iter().map(|b| b.mass).sum::<f64>()
                }
            })
            .sum()
    }

    /// Sum of the lengths of all links, rigid and flexible (hinge radius included), m (the L of
    /// E = M L²/T²; payload sizes are not counted).
    pub fn total_length(&self) -> f64 {
        self.joints
            .iter()
            .map(|j| match &j.link {
                LinkDesc::Rigid(r) => r.length,
                LinkDesc::Flexible(f) => f.length + f.hinge.as_ref().map_or(0.0, |h| h.radius),
            })
            .sum()
    }
}

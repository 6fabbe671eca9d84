//! The immutable model of a flexible serial chain, built once from a validated description.
//!
//! The chain becomes a list of frames in topological order (joint frames, hinge frames, beam-tip
//! frames), rigid bodies fixed to frames, and the beams' mass, lumped *exactly* at Gauss points:
//! the kinetic-energy integrands of a cubic Hermite beam are polynomials of degree 6 along the
//! beam, so 4-point Gauss–Legendre quadrature per element reproduces the consistent mass matrix
//! and every inertial coupling term without approximation.

use crate::desc::{BodyDesc, ChainDesc, FlexLinkDesc, LinkDesc, Site};
use flex_fem::hermite::{shape, GAUSS4};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// How a frame moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Motion {
    /// Rotation by generalised coordinate `coord` (rad) about the unit `axis` (parent frame),
    /// through the frame's origin: a joint or a virtual hinge.
    Revolute { axis: Vector3<f64>, coord: usize },
    /// A beam's tip frame: translation `length·dir + w·bend` and rotation by the tip slope θ
    /// about `normal = dir × bend`, with w = q[`w`], θ = q[`theta`].
    BeamTip {
        dir: Vector3<f64>,
        bend: Vector3<f64>,
        normal: Vector3<f64>,
        length: f64,
        w: usize,
        theta: usize,
    },
}

/// One frame of the chain: `parent` (None = inertial frame), the constant `offset` of its origin
/// in the parent frame (m), and its motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrameDef {
    pub parent: Option<usize>,
    pub offset: Vector3<f64>,
    pub motion: Motion,
    /// K = [a]× for the unit axis a the frame turns about, and K²: constants of Rodrigues'
    /// formula, formed once here rather than in every kinematic pass.
    pub turn_k: Matrix3<f64>,
    pub turn_k2: Matrix3<f64>,
}

/// A rigid body fixed in a frame: mass (kg), centre of mass (m) and inertia about it (kg·m²),
/// both in that frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RigidBody {
    pub frame: usize,
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
    /// Some(c) if `inertia` is exactly c·1 (a sphere, a point mass): then its world-axes inertia
    /// R I Rᵀ is c·1 too, and the dynamics skip the two 3 × 3 products.
    pub isotropic: Option<f64>,
}

impl RigidBody {
    fn new(frame: usize, mass: f64, com: Vector3<f64>, inertia: Matrix3<f64>) -> Self {
        let c = inertia[(0, 0)];
        let isotropic = (inertia == Matrix3::from_diagonal_element(c)).then_some(c);
        RigidBody {
            frame,
            mass,
            com,
            inertia,
            isotropic,
        }
    }

    /// The inertia about the centre of mass in world axes, R I Rᵀ for the frame rotation `r`.
    #[inline]
    pub fn world_inertia<S: nalgebra::RealField + Copy>(&self, r: &Matrix3<S>) -> Matrix3<S> {
        match self.isotropic {
            Some(c) => Matrix3::from_diagonal_element(nalgebra::convert(c)),
            None => r * self.inertia.map(nalgebra::convert::<f64, S>) * r.transpose(),
        }
    }
}

/// A quadrature point of a beam's mass: position `x·dir + w(x)·bend` in the beam's root frame,
/// with w(x) = Σ coef·q[index] over the (at most 4) non-clamped shape functions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MassPoint {
    pub frame: usize,
    pub mass: f64,
    pub axial: Vector3<f64>,
    pub bend: Vector3<f64>,
    pub shape: [(usize, f64); 4],
    pub nshape: usize,
}

/// Where a flexible link's beam sits in the model (for strain gauges, plots and tip positions).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamInfo {
    /// Index of the joint (link) the beam belongs to.
    pub link: usize,
    /// The beam as a finite-element model (clamped at its root).
    pub fem: flex_fem::beam::Beam,
    /// Index in q of the beam's first elastic coordinate (its coordinates are contiguous).
    pub first_coord: usize,
    /// Frame index of the beam root (hinge frame or joint frame).
    pub(crate) root_frame: usize,
    /// Frame index of the beam tip.
    pub(crate) tip_frame: usize,
    pub(crate) dir: Vector3<f64>,
    pub(crate) bend: Vector3<f64>,
}

/// The validated, immutable model of a fixed-base flexible serial manipulator.
///
/// Generalised coordinates q = (q_r, q_e): the m joint angles (rad) in chain order, then the s
/// elastic coordinates link by link: a virtual hinge's rotation (rad) first, then the beam's
/// (deflection m, slope rad) of each node root to tip. The state is x = (q_r, q_e, q̇_r, q̇_e).
#[derive(Debug, Clone)]
pub struct Model {
    desc: ChainDesc,
    m: usize,
    s: usize,
    pub(crate) frames: Vec<FrameDef>,
    /// Per frame: whether an elastic coordinate moves it (its own motion or an ancestor's), i.e.
    /// whether a body fixed in it can have non-zero partial velocities for elastic coordinates.
    pub(crate) frames_moved_by_elastic: Vec<bool>,
    pub(crate) bodies: Vec<RigidBody>,
    pub(crate) points: Vec<MassPoint>,
    pub(crate) beams: Vec<BeamInfo>,
    /// Frame in which each link's tip sits, with the tip's offset in it (m).
    pub(crate) link_tip: Vec<(usize, Vector3<f64>)>,
    pub(crate) gravity: Vector3<f64>,
    stiffness: DMatrix<f64>,
    strain_stiffness: DMatrix<f64>,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn m3(a: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[i][j])
}

impl Model {
    /// Builds the model from a validated description. Structural checks that the file loader
    /// cannot make (none today) would fail here; the loader guarantees positive masses, lengths
    /// and stiffnesses, unit axes, and `bending ⊥ direction`.
    pub fn new(desc: ChainDesc) -> Self {
        let m = desc.joints.len();
        let s: usize = desc
            .joints
            .iter()
            .map(|j| match &j.link {
                LinkDesc::Rigid(_) => 0,
                LinkDesc::Flexible(f) => 2 * f.elements + usize::from(f.hinge.is_some()),
            })
            .sum();
        let mut model = Model {
            m,
            s,
            frames: Vec::new(),
            frames_moved_by_elastic: Vec::new(),
            bodies: Vec::new(),
            points: Vec::new(),
            beams: Vec::new(),
            link_tip: Vec::new(),
            gravity: v3(desc.gravity),
            stiffness: DMatrix::zeros(s, s),
            strain_stiffness: DMatrix::zeros(s, s),
            desc: ChainDesc {
                name: String::new(),
                gravity: [0.0; 3],
                joints: Vec::new(),
            },
        };
        // The parent of joint i's frame is the tip of link i-1 (the inertial frame for i = 0).
        let mut parent: (Option<usize>, Vector3<f64>) = (None, Vector3::zeros());
        let mut next_elastic = m;
        for (i, joint) in desc.joints.iter().enumerate() {
            let jf = model.push_frame(
                parent.0,
                parent.1 + v3(joint.origin),
                Motion::Revolute {
                    axis: v3(joint.axis),
                    coord: i,
                },
            );
            let tip = match &joint.link {
                LinkDesc::Rigid(r) => {
                    let tip = v3(r.direction) * r.length;
                    model
                        .bodies
                        .push(RigidBody::new(jf, r.mass, v3(r.com), m3(r.inertia)));
                    for b in &r.bodies {
                        let base = if b.site == Site::Tip {
                            tip
                        } else {
                            Vector3::zeros()
                        };
                        model.push_body(jf, base, b);
                    }
                    (jf, tip)
                }
                LinkDesc::Flexible(f) => {
                    let tip_frame = model.push_flexible(i, jf, f, &mut next_elastic);
                    (tip_frame, Vector3::zeros())
                }
            };
            model.link_tip.push(tip);
            parent = (Some(tip.0), tip.1);
        }
        debug_assert_eq!(next_elastic, m + s);
        model.desc = desc;
        model
    }

    fn push_frame(&mut self, parent: Option<usize>, offset: Vector3<f64>, motion: Motion) -> usize {
        let own = match motion {
            Motion::Revolute { coord, .. } => coord >= self.m,
            Motion::BeamTip { .. } => true,
        };
        let inherited = parent.is_some_and(|p| self.frames_moved_by_elastic[p]);
        self.frames_moved_by_elastic.push(own || inherited);
        let axis = match motion {
            Motion::Revolute { axis, .. } => axis,
            Motion::BeamTip { normal, .. } => normal,
        };
        let turn_k = axis.cross_matrix();
        self.frames.push(FrameDef {
            parent,
            offset,
            motion,
            turn_k,
            turn_k2: turn_k * turn_k,
        });
        self.frames.len() - 1
    }

    fn push_body(&mut self, frame: usize, base: Vector3<f64>, b: &BodyDesc) {
        self.bodies.push(RigidBody::new(
            frame,
            b.mass,
            base + v3(b.com),
            m3(b.inertia),
        ));
    }

    /// Adds the frames, bodies, mass points and stiffness of a flexible link; returns its tip frame.
    fn push_flexible(
        &mut self,
        link: usize,
        joint_frame: usize,
        f: &FlexLinkDesc,
        next_elastic: &mut usize,
    ) -> usize {
        let dir = v3(f.direction);
        let bend = v3(f.bending);
        for b in f.bodies.iter().filter(|b| b.site == Site::Root) {
            self.push_body(joint_frame, Vector3::zeros(), b);
        }
        let root = match &f.hinge {
            Some(h) => {
                let coord = *next_elastic;
                *next_elastic += 1;
                let e = coord - self.m;
                self.stiffness[(e, e)] = h.stiffness;
                let axis = v3(h.axis);
                let hf = self.push_frame(
                    Some(joint_frame),
                    dir * h.radius,
                    Motion::Revolute { axis, coord },
                );
                // The hinge's inertia acts about its axis only: it models the rotational inertia
                // the vibration test identified, not a body with mass.
                self.bodies.push(RigidBody::new(
                    hf,
                    0.0,
                    Vector3::zeros(),
                    axis * axis.transpose() * h.inertia,
                ));
                hf
            }
            None => joint_frame,
        };
        let fem = flex_fem::beam::Beam {
            length: f.length,
            ei: f.ei,
            mass_per_length: f.mass_per_length,
            elements: f.elements,
        };
        let first = *next_elastic;
        *next_elastic += 2 * f.elements;
        let k = fem.stiffness_matrix();
        let e0 = first - self.m;
        for a in 0..k.nrows() {
            for b in 0..k.ncols() {
                self.stiffness[(e0 + a, e0 + b)] = k[(a, b)];
                self.strain_stiffness[(e0 + a, e0 + b)] = k[(a, b)];
            }
        }
        let le = f.length / f.elements as f64;
        for el in 0..f.elements {
            for &(xi, wgt) in GAUSS4.iter() {
                let n = shape(xi, le);
                let mut pt = MassPoint {
                    frame: root,
                    mass: f.mass_per_length * le * wgt,
                    axial: dir * ((el as f64 + xi) * le),
                    bend,
                    shape: [(0, 0.0); 4],
                    nshape: 0,
                };
                // Local shape function a of element el acts on node el + a/2 (node 0 is the
                // clamped root and carries no coordinate).
                for (a, &na) in n.iter().enumerate() {
                    let node = el + a / 2;
                    if node > 0 {
                        pt.shape[pt.nshape] = (first + 2 * (node - 1) + a % 2, na);
                        pt.nshape += 1;
                    }
                }
                self.points.push(pt);
            }
        }
        let tip = self.push_frame(
            Some(root),
            Vector3::zeros(),
            Motion::BeamTip {
                dir,
                bend,
                normal: dir.cross(&bend),
                length: f.length,
                w: first + 2 * f.elements - 2,
                theta: first + 2 * f.elements - 1,
            },
        );
        for b in f.bodies.iter().filter(|b| b.site == Site::Tip) {
            self.push_body(tip, Vector3::zeros(), b);
        }
        self.beams.push(BeamInfo {
            link,
            fem,
            first_coord: first,
            root_frame: root,
            tip_frame: tip,
            dir,
            bend,
        });
        tip
    }

    /// The description the model was built from.
    pub fn desc(&self) -> &ChainDesc {
        &self.desc
    }
    /// Number of joints m (rigid coordinates).
    pub fn n_rigid(&self) -> usize {
        self.m
    }
    /// Number of elastic coordinates s.
    pub fn n_elastic(&self) -> usize {
        self.s
    }
    /// Number of generalised coordinates m + s.
    pub fn n_coords(&self) -> usize {
        self.m + self.s
    }
    /// State dimension n = 2(m + s).
    pub fn n_state(&self) -> usize {
        2 * (self.m + self.s)
    }
    /// Stiffness K (s × s) of the elastic coordinates: beams and virtual hinges, N/m, N, N·m/rad.
    pub fn stiffness(&self) -> &DMatrix<f64> {
        &self.stiffness
    }
    /// The beams' part of K only (a hinge's spring is not strain energy, thesis §4.3.4).
    pub fn strain_stiffness(&self) -> &DMatrix<f64> {
        &self.strain_stiffness
    }
    /// The flexible links' beams in chain order.
    pub fn beams(&self) -> &[BeamInfo] {
        &self.beams
    }
    /// Gravitational acceleration in the inertial frame, m/s².
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }
    /// Joint names in chain order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.desc.joints.iter().map(|j| j.name.as_str())
    }
    /// Number of frames (for workspaces).
    pub(crate) fn n_frames(&self) -> usize {
        self.frames.len()
    }
}

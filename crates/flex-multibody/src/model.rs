//! The immutable model of a flexible serial chain, built once from a validated description.
//!
//! The chain becomes a list of frames in topological order (joint frames, hinge frames, beam-tip
//! frames), rigid bodies fixed to frames, and the beams' mass, lumped *exactly* at Gauss points:
//! the kinetic-energy integrands of a cubic Hermite beam are polynomials of degree 6 along the
//! beam, so 4-point Gauss–Legendre quadrature per element reproduces the consistent mass matrix
//! and every inertial coupling term without approximation. A beam that keeps modal coordinates
//! has its inertia carried, just as exactly, by K + 2 points (`reduction::modal_mass_points`).

use crate::desc::{BodyDesc, ChainDesc, FlexLinkDesc, LinkDesc, Site};
use crate::reduction;
use flex_fem::hermite::{shape, GAUSS4};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// How a frame moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Motion {
    /// Rotation by generalised coordinate `coord` (rad) about the unit `axis` (parent frame),
    /// through the frame's origin: a joint or a virtual hinge.
    Revolute { axis: Vector3<f64>, coord: usize },
    /// A beam's tip frame: translation `length·dir + w·bend` and rotation by the tip slope θ
    /// about `normal = dir × bend`, with w and θ the linear combinations of the beam's
    /// coordinates in the frame's `slide` and `turn` (a single nodal coordinate each, or a
    /// row of the modal basis).
    BeamTip {
        dir: Vector3<f64>,
        bend: Vector3<f64>,
        normal: Vector3<f64>,
        length: f64,
    },
}

/// A linear combination Σ coef·q[index] of generalised coordinates (index, coef pairs).
pub(crate) type Terms = Vec<(usize, f64)>;

/// How a frame turns or slides: by one coordinate itself (a joint's, a hinge's, a nodal beam
/// tip's), or by a combination of several (a modal beam tip's row of Φ). The unit case is
/// computed without the multiplications by 1, so a model without modal links runs exactly the
/// operations it ran before combinations existed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Combination {
    Unit([(usize, f64); 1]),
    Sum(Terms),
}

impl Combination {
    /// The combination of one coordinate with coefficient 1.
    pub fn unit(index: usize) -> Self {
        Combination::Unit([(index, 1.0)])
    }

    /// Its (index, coef) pairs (coef 1 for a unit combination).
    #[inline]
    pub fn terms(&self) -> &[(usize, f64)] {
        match self {
            Combination::Unit(t) => t,
            Combination::Sum(t) => t,
        }
    }

    /// Σ coef·v[index] in the scalar of `v`; v[index] itself for a unit combination.
    #[inline]
    pub fn eval<S: nalgebra::RealField + Copy>(&self, v: &[S]) -> S {
        match self {
            Combination::Unit([(i, _)]) => v[*i],
            Combination::Sum(t) => crate::kinematics::combination(t, v),
        }
    }

    /// dst[base + index − first] += coef·x for every term with index ≥ `first` (the partial
    /// velocities a frame's own coordinates add: `first` = 0 over all coordinates, m over the
    /// elastic ones only).
    #[inline]
    pub fn scatter<S: nalgebra::RealField + Copy>(
        &self,
        dst: &mut [Vector3<S>],
        base: usize,
        first: usize,
        x: Vector3<S>,
    ) {
        match self {
            Combination::Unit([(i, _)]) => {
                if *i >= first {
                    dst[base + i - first] += x;
                }
            }
            Combination::Sum(t) => {
                for &(i, cf) in t.iter().filter(|(i, _)| *i >= first) {
                    dst[base + i - first] += x * crate::kinematics::c::<S>(cf);
                }
            }
        }
    }
}

/// One frame of the chain: `parent` (None = inertial frame), the constant `offset` of its origin
/// in the parent frame (m), and its motion.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FrameDef {
    pub parent: Option<usize>,
    pub offset: Vector3<f64>,
    pub motion: Motion,
    /// The unit axis (parent frame) the frame turns about, and the angle it turns by as a
    /// combination of coordinates: a joint's or hinge's own coordinate, or a beam's tip slope.
    pub axis: Vector3<f64>,
    pub turn: Combination,
    /// For a beam tip: the direction (parent frame) it slides along and the deflection as a
    /// combination of coordinates.
    pub slide: Option<(Vector3<f64>, Combination)>,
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

/// A point of a beam's mass: position `axial + w·bend` in the beam's root frame, with
/// w = Σ coef·q[index] over `shape`: a Gauss point with the (at most 4) non-clamped shape
/// functions of its element, or a point of a modal beam's exact compression
/// (`reduction::modal_mass_points`) with one coefficient per mode.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MassPoint {
    pub frame: usize,
    pub mass: f64,
    pub axial: Vector3<f64>,
    pub bend: Vector3<f64>,
    pub shape: Terms,
}

/// Where a flexible link's beam sits in the model (for strain gauges, plots and tip positions).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamInfo {
    /// Index of the joint (link) the beam belongs to.
    pub link: usize,
    /// The beam as a finite-element model (clamped at its root).
    pub fem: flex_fem::beam::Beam,
    /// Index in q of the beam's first elastic coordinate (its coordinates are contiguous):
    /// the finite-element coordinates (deflection m, slope rad of each node root to tip), or
    /// with a modal reduction the modal amplitudes η (m, see [`BeamInfo::modal_basis`]).
    pub first_coord: usize,
    /// Index in q of the link's virtual-hinge coordinate (rad), if it has a hinge.
    pub hinge_coord: Option<usize>,
    /// The modal basis Φ (2·elements × K, nodal = Φ η) when the beam keeps K modes.
    pub(crate) basis: Option<nalgebra::DMatrix<f64>>,
    /// Angular frequencies (rad/s) of the kept modes of the beam alone (clamped, with its tip
    /// bodies); empty without a reduction.
    pub(crate) basis_frequencies: Vec<f64>,
    /// (ΦᵀMΦ)⁻¹ΦᵀM: nodal coordinates to the nearest modal ones in kinetic energy.
    pub(crate) to_modal: Option<nalgebra::DMatrix<f64>>,
    /// Frame index of the beam root (hinge frame or joint frame).
    pub(crate) root_frame: usize,
    /// Frame index of the beam tip.
    pub(crate) tip_frame: usize,
    pub(crate) dir: Vector3<f64>,
    pub(crate) bend: Vector3<f64>,
}

impl BeamInfo {
    /// Number of the beam's elastic coordinates: 2·elements, or the modes kept.
    pub fn n_coords(&self) -> usize {
        self.basis.as_ref().map_or(self.fem.dofs(), |b| b.ncols())
    }

    /// The modal basis Φ (2·elements × K; nodal coordinates = Φ η) when the beam keeps K modes:
    /// each column is scaled so that its largest nodal deflection is 1, so η is in m.
    pub fn modal_basis(&self) -> Option<&DMatrix<f64>> {
        self.basis.as_ref()
    }

    /// Natural frequencies (Hz) of the kept modes of the beam alone, clamped at its root with
    /// its tip bodies; empty without a modal reduction.
    pub fn basis_frequencies_hz(&self) -> Vec<f64> {
        self.basis_frequencies
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    }

    /// The projection of nodal coordinates onto the beam's coordinates: (ΦᵀMΦ)⁻¹ΦᵀM (the
    /// modal amplitudes nearest in kinetic energy, M the beam's mass with its tip bodies) with
    /// a modal reduction, None without one (the coordinates are the nodal ones).
    pub fn nodal_to_coords(&self) -> Option<&DMatrix<f64>> {
        self.to_modal.as_ref()
    }

    /// Nodal coordinate `dof` (deflection m or slope rad, 0 ≤ dof < 2·elements) from the
    /// beam's coordinates `qb`.
    fn nodal(&self, qb: &[f64], dof: usize) -> f64 {
        match &self.basis {
            None => qb[dof],
            Some(phi) => (0..phi.ncols()).map(|c| phi[(dof, c)] * qb[c]).sum(),
        }
    }

    fn check_position(&self, x: f64) -> Result<flex_fem::Location, crate::DynamicsError> {
        self.fem
            .locate(x)
            .map_err(|_| crate::DynamicsError::OutOfRange {
                what: "position along the beam (m)",
                value: x,
                min: 0.0,
                max: self.fem.length,
            })
    }

    /// Σ basis(ξ)_a · nodal_a at `x` for the beam's coordinates `qb`; allocates nothing.
    fn interpolate(
        &self,
        x: f64,
        qb: &[f64],
        basis: fn(f64, f64) -> [f64; 4],
    ) -> Result<f64, crate::DynamicsError> {
        crate::dynamics::check_len("beam coordinates", qb.len(), self.n_coords())?;
        let loc = self.check_position(x)?;
        let n = basis(loc.xi, self.fem.element_length());
        Ok(loc
            .dofs
            .iter()
            .zip(n)
            .filter_map(|(d, na)| d.map(|i| na * self.nodal(qb, i)))
            .sum())
    }

    /// Deflection w(x) (m) at `x` (m from the root) for the beam's coordinates `qb`.
    pub fn deflection(&self, x: f64, qb: &[f64]) -> Result<f64, crate::DynamicsError> {
        self.interpolate(x, qb, flex_fem::hermite::shape)
    }

    /// Slope w'(x) (rad) at `x` (m) for the beam's coordinates `qb`.
    pub fn slope(&self, x: f64, qb: &[f64]) -> Result<f64, crate::DynamicsError> {
        self.interpolate(x, qb, flex_fem::hermite::shape_dx)
    }

    /// Bending moment EI·w''(x) (N·m) at `x` (m) for the beam's coordinates `qb`: the finite
    /// elements' second shape derivatives, through Φ for a modal beam (what a strain gauge
    /// reads).
    pub fn bending_moment(&self, x: f64, qb: &[f64]) -> Result<f64, crate::DynamicsError> {
        Ok(self.fem.ei * self.interpolate(x, qb, flex_fem::hermite::shape_dxx)?)
    }

    /// ∂w(x)/∂q_b for each of the beam's coordinates (length [`BeamInfo::n_coords`]): the
    /// generalised force of a unit transverse force at `x` (m); with `slope`, ∂w'(x)/∂q_b, that
    /// of a unit moment.
    pub fn coefficients(&self, x: f64, slope: bool) -> Result<Vec<f64>, crate::DynamicsError> {
        let nb = self.n_coords();
        let mut unit = vec![0.0; nb];
        let mut out = vec![0.0; nb];
        let basis = if slope {
            flex_fem::hermite::shape_dx
        } else {
            flex_fem::hermite::shape
        };
        for (b, o) in out.iter_mut().enumerate() {
            unit[b] = 1.0;
            *o = self.interpolate(x, &unit, basis)?;
            unit[b] = 0.0;
        }
        Ok(out)
    }
}

/// The validated, immutable model of a fixed-base flexible serial manipulator.
///
/// Generalised coordinates q = (q_r, q_e): the m joint angles (rad) in chain order, then the s
/// elastic coordinates link by link: a virtual hinge's rotation (rad) first, then the beam's
/// (deflection m, slope rad) of each node root to tip, or its modal amplitudes (m) when the link
/// keeps `modes`. The state is x = (q_r, q_e, q̇_r, q̇_e).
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
    /// Structural damping D (s × s) of the elastic coordinates, N·s/m and the like; zero when
    /// no link is damped (`damped` false).
    damping: DMatrix<f64>,
    pub(crate) damped: bool,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn m3(a: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[i][j])
}

/// How a modal beam's mass enters the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Lumping {
    /// K + 2 points carrying the beam's inertia exactly (`reduction::modal_mass_points`).
    Compressed,
    /// The 4 Gauss points per element with dense modal coefficients: the same inertia at the
    /// cost of the mesh, kept to test the compression against.
    #[cfg(test)]
    Gauss,
}

/// Elastic coordinates a flexible link contributes: its hinge's, then its beam's.
pub(crate) fn link_coords(f: &FlexLinkDesc) -> usize {
    usize::from(f.hinge.is_some()) + f.modes.unwrap_or(2 * f.elements)
}

impl Model {
    /// Builds the model from a validated description; the loader guarantees positive masses,
    /// lengths and stiffnesses, unit axes, `bending ⊥ direction`, 1 ≤ `modes` ≤ 2·elements,
    /// a finite non-negative `damping_ratio`, and that every reduced or damped link's
    /// finite-element eigenproblem has a solution (`file::load_model` solves it).
    ///
    /// # Panics
    /// If a link with `modes` or a `damping_ratio` has a finite-element eigenproblem without a
    /// solution, which only a description that no loader checked can have (non-finite
    /// stiffness or mass matrices from overflowing parameters).
    pub fn new(desc: ChainDesc) -> Self {
        Self::build(desc, Lumping::Compressed)
    }

    pub(crate) fn build(desc: ChainDesc, lumping: Lumping) -> Self {
        let m = desc.joints.len();
        let s: usize = desc
            .joints
            .iter()
            .map(|j| match &j.link {
                LinkDesc::Rigid(_) => 0,
                LinkDesc::Flexible(f) => link_coords(f),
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
            damping: DMatrix::zeros(s, s),
            damped: false,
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
            let jf = model.push_revolute(parent.0, parent.1 + v3(joint.origin), v3(joint.axis), i);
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
                    let tip_frame = model.push_flexible(i, jf, f, &mut next_elastic, lumping);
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

    /// Adds a joint or hinge frame turning about `axis` by coordinate `coord`.
    fn push_revolute(
        &mut self,
        parent: Option<usize>,
        offset: Vector3<f64>,
        axis: Vector3<f64>,
        coord: usize,
    ) -> usize {
        self.push_frame(
            parent,
            offset,
            Motion::Revolute { axis, coord },
            Combination::unit(coord),
            None,
        )
    }

    fn push_frame(
        &mut self,
        parent: Option<usize>,
        offset: Vector3<f64>,
        motion: Motion,
        turn: Combination,
        slide: Option<(Vector3<f64>, Combination)>,
    ) -> usize {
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
            axis,
            turn,
            slide,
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

    /// Adds the frames, bodies, mass points, stiffness and damping of a flexible link; returns
    /// its tip frame.
    fn push_flexible(
        &mut self,
        link: usize,
        joint_frame: usize,
        f: &FlexLinkDesc,
        next_elastic: &mut usize,
        lumping: Lumping,
    ) -> usize {
        let dir = v3(f.direction);
        let bend = v3(f.bending);
        for b in f.bodies.iter().filter(|b| b.site == Site::Root) {
            self.push_body(joint_frame, Vector3::zeros(), b);
        }
        let link_first = *next_elastic;
        let (root, hinge_coord) = match &f.hinge {
            Some(h) => {
                let coord = *next_elastic;
                *next_elastic += 1;
                let e = coord - self.m;
                self.stiffness[(e, e)] = h.stiffness;
                let axis = v3(h.axis);
                let hf = self.push_revolute(Some(joint_frame), dir * h.radius, axis, coord);
                // The hinge's inertia acts about its axis only: it models the rotational inertia
                // the vibration test identified, not a body with mass.
                self.bodies.push(RigidBody::new(
                    hf,
                    0.0,
                    Vector3::zeros(),
                    axis * axis.transpose() * h.inertia,
                ));
                (hf, Some(coord))
            }
            None => (joint_frame, None),
        };
        let fem = reduction::fem_beam(f);
        let nodal = fem.dofs();
        let reduced = f.modes.map(|k| {
            reduction::beam_reduction(f, k)
                .unwrap_or_else(|e| panic!("modal basis of link {link}: {e}"))
        });
        let first = *next_elastic;
        let coords = reduced.as_ref().map_or(nodal, |r| r.basis.shapes.ncols());
        *next_elastic += coords;
        let kfe = fem.stiffness_matrix();
        let k = match &reduced {
            None => kfe,
            Some(r) => {
                let kr = r.basis.shapes.transpose() * &kfe * &r.basis.shapes;
                (&kr + kr.transpose()) * 0.5
            }
        };
        let e0 = first - self.m;
        for a in 0..k.nrows() {
            for b in 0..k.ncols() {
                self.stiffness[(e0 + a, e0 + b)] = k[(a, b)];
                self.strain_stiffness[(e0 + a, e0 + b)] = k[(a, b)];
            }
        }
        let le = f.length / f.elements as f64;
        match (&reduced, lumping) {
            (None, _) => {
                for el in 0..f.elements {
                    for &(xi, wgt) in GAUSS4.iter() {
                        let n = shape(xi, le);
                        // Local shape function a of element el acts on node el + a/2 (node 0 is
                        // the clamped root and carries no coordinate).
                        let shape = n
                            .iter()
                            .enumerate()
                            .filter(|(a, _)| el + a / 2 > 0)
                            .map(|(a, &na)| (first + 2 * (el + a / 2 - 1) + a % 2, na))
                            .collect();
                        self.points.push(MassPoint {
                            frame: root,
                            mass: f.mass_per_length * le * wgt,
                            axial: dir * ((el as f64 + xi) * le),
                            bend,
                            shape,
                        });
                    }
                }
            }
            (Some(r), Lumping::Compressed) => {
                for pt in reduction::modal_mass_points(&fem, &r.basis.shapes) {
                    self.points.push(MassPoint {
                        frame: root,
                        mass: pt.mass,
                        axial: dir * pt.x,
                        bend,
                        shape: pt
                            .coefs
                            .iter()
                            .enumerate()
                            .map(|(c, &v)| (first + c, v))
                            .collect(),
                    });
                }
            }
            #[cfg(test)]
            (Some(r), Lumping::Gauss) => {
                let phi = &r.basis.shapes;
                for el in 0..f.elements {
                    for &(xi, wgt) in GAUSS4.iter() {
                        let n = shape(xi, le);
                        let mut coefs = vec![0.0; coords];
                        for (a, &na) in n.iter().enumerate() {
                            let node = el + a / 2;
                            if node > 0 {
                                for (c, v) in coefs.iter_mut().enumerate() {
                                    *v += na * phi[(2 * (node - 1) + a % 2, c)];
                                }
                            }
                        }
                        self.points.push(MassPoint {
                            frame: root,
                            mass: f.mass_per_length * le * wgt,
                            axial: dir * ((el as f64 + xi) * le),
                            bend,
                            shape: coefs
                                .iter()
                                .enumerate()
                                .map(|(c, &v)| (first + c, v))
                                .collect(),
                        });
                    }
                }
            }
        }
        // The tip's deflection and slope: the last node's coordinates, or their rows of Φ.
        let (w_tip, theta_tip) = match &reduced {
            None => (
                Combination::unit(first + nodal - 2),
                Combination::unit(first + nodal - 1),
            ),
            Some(r) => {
                let row = |i: usize| {
                    Combination::Sum(
                        (0..coords)
                            .map(|c| (first + c, r.basis.shapes[(i, c)]))
                            .collect(),
                    )
                };
                (row(nodal - 2), row(nodal - 1))
            }
        };
        let normal = dir.cross(&bend);
        let tip = self.push_frame(
            Some(root),
            Vector3::zeros(),
            Motion::BeamTip {
                dir,
                bend,
                normal,
                length: f.length,
            },
            theta_tip,
            Some((bend, w_tip)),
        );
        for b in f.bodies.iter().filter(|b| b.site == Site::Tip) {
            self.push_body(tip, Vector3::zeros(), b);
        }
        if f.damping_ratio > 0.0 {
            let kept = usize::from(f.hinge.is_some()) + coords;
            let basis = reduced.as_ref().map(|r| &r.basis.shapes);
            let t = reduction::link_transform(f, basis);
            let d = reduction::link_damping(f, &t)
                .unwrap_or_else(|e| panic!("damping of link {link}: {e}"));
            let d0 = link_first - self.m;
            self.damping.view_mut((d0, d0), (kept, kept)).copy_from(&d);
            self.damped = true;
        }
        let (basis, basis_frequencies, to_modal) = match reduced {
            Some(r) => (
                Some(r.basis.shapes),
                r.basis.angular_frequencies,
                Some(r.to_modal),
            ),
            None => (None, Vec::new(), None),
        };
        self.beams.push(BeamInfo {
            link,
            fem,
            first_coord: first,
            hinge_coord,
            basis,
            basis_frequencies,
            to_modal,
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
    /// Structural damping D (s × s) of the elastic coordinates: the generalised force on them
    /// is −D q̇_e (N·s/m, N·s, N·m·s/rad entries). Zero without damped links.
    pub fn damping(&self) -> &DMatrix<f64> {
        &self.damping
    }
    /// Whether any link has structural damping.
    pub fn is_damped(&self) -> bool {
        self.damped
    }
    /// Power dissipated by the structural damping at elastic rates `qd_e` (length s), W:
    /// q̇_eᵀ D q̇_e ≥ 0.
    pub fn damping_power(&self, qd_e: &[f64]) -> f64 {
        if !self.damped {
            return 0.0;
        }
        let s = self.s;
        let mut p = 0.0;
        for a in 0..s {
            for b in 0..s {
                p += qd_e[a] * self.damping[(a, b)] * qd_e[b];
            }
        }
        p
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

//! The input parameterisation of the optimiser (thesis §3.2.1): clamped interpolatory cubic
//! splines of the joint accelerations through N uniform interior knots.
//!
//! Each input channel u(t) (a joint acceleration, rad/s²) is the cubic spline through the knots
//! tₖ = k·h, k = 0..N+1, h = T/(N+1), with u(t₀) = u(t_{N+1}) = 0, the N interior values
//! U₁..U_N as the unknowns of the optimiser, and the clamped end conditions u̇(0) = u̇(T) = 0.
//!
//! The spline is built from its moments Mₖ = ü(tₖ) (second derivatives at the knots), which
//! solve a symmetric tridiagonal system (see [`SplineBasis`]). Each of the N+1 intervals then
//! carries an explicit cubic in the local time s = t − tⱼ together with the exact values of
//! ∫₀ᵗ u and ∫₀ᵗ∫₀ˢ u at its left end, so the joint rates q̇_r = ∫u and angles q_r = q_r(0) + ∫∫u
//! of a rest-to-rest motion are evaluated in closed form, with no numerical integration.
//!
//! Outside [0, T] the input is continued by zero: a rest-to-rest motion holds still before it
//! starts and coasts at the final rate (zero for a proper task) after it ends. The continuation
//! is C¹ because u(0) = u̇(0) = u(T) = u̇(T) = 0.
//!
//! Index conventions: the thesis numbers knots 0..N+1 with the unknowns at 1..N. In slices the
//! unknowns are 0-based: entry k (0 ≤ k < N) is the value at the knot t_{k+1} = (k+1)·h. Multi-
//! channel values are stored knot-major, as the rows of the thesis's U ∈ ℝ^{N×m} (eq. 3.9):
//! `values[k * m + c]` is channel c at knot t_{k+1}.

use thiserror::Error;

/// Largest Gauss–Legendre rule offered per interval. Far more than any smooth integrand over one
/// knot interval needs; the cap only guards against absurd requests.
pub const MAX_POINTS_PER_INTERVAL: usize = 64;

/// Errors of spline construction and evaluation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SplineError {
    /// The duration T (s) must be positive and finite.
    #[error("duration must be positive and finite, got {0} s")]
    InvalidDuration(f64),
    /// At least one interior knot is needed.
    #[error("a spline needs at least one interior knot")]
    NoKnots,
    /// A slice had the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Length {
        /// Which argument.
        what: &'static str,
        /// The length required.
        expected: usize,
        /// The length supplied.
        got: usize,
    },
    /// A multi-channel value slice whose length is not a positive multiple of N.
    #[error("{len} values are not a positive multiple of the {knots} knots")]
    NotMultipleOfKnots {
        /// Length supplied.
        len: usize,
        /// Number of interior knots N.
        knots: usize,
    },
    /// An unknown's index was ≥ N.
    #[error("knot index {index} out of range for {knots} interior knots")]
    KnotIndex {
        /// The index supplied (0-based unknown index).
        index: usize,
        /// Number of interior knots N.
        knots: usize,
    },
    /// A Gauss–Legendre rule outside 1..=[`MAX_POINTS_PER_INTERVAL`] points was requested.
    #[error("points per interval must be in 1..={MAX_POINTS_PER_INTERVAL}, got {0}")]
    QuadraturePoints(usize),
    /// A spline and a basis of different (T, N) were combined.
    #[error("spline built on a different basis (T, N)")]
    BasisMismatch,
    /// A tridiagonal matrix that is not strictly diagonally dominant (so a solve without
    /// pivoting is not guaranteed stable).
    #[error("tridiagonal matrix is not strictly diagonally dominant at row {0}")]
    NotDiagonallyDominant(usize),
}

/// LDLᵀ-style factor of a symmetric, strictly diagonally dominant tridiagonal matrix, for
/// repeated O(n) solves (the Thomas algorithm).
///
/// Why no pivoting: for a strictly diagonally dominant tridiagonal matrix every pivot of the
/// elimination satisfies |pᵢ| ≥ |dᵢ| − |eᵢ₋₁| > |eᵢ| (induction on |eᵢ₋₁/pᵢ₋₁| < 1), so the
/// multipliers are bounded by 1 and the elimination is backward stable without row exchanges.
/// The clamped-spline moment matrix (diagonal 2, 4, …, 4, 2, off-diagonal 1) is such a matrix,
/// and symmetric positive definite besides; its pivots decrease monotonically from 4 towards
/// 2 + √3 in the interior and end at ≈ √3, so no pivot comes close to zero at any N.
///
/// Why hand-written: the factor is computed once per knot count, after which each solve is two
/// sweeps of O(n) flops over caller-owned storage, with no allocation — a dense or general banded
/// solver would cost O(n²)–O(n³) or allocate per call.
#[derive(Debug, Clone, PartialEq)]
pub struct SymmetricTridiagonal {
    /// Off-diagonal entries e₀..e_{n−2}.
    off: Vec<f64>,
    /// Elimination multipliers lᵢ = eᵢ₋₁ / pᵢ₋₁ (l₀ unused, kept 0 for alignment).
    mult: Vec<f64>,
    /// Reciprocal pivots 1/pᵢ.
    inv_pivot: Vec<f64>,
}

impl SymmetricTridiagonal {
    /// Factors the matrix with diagonal `diag` (length n ≥ 1) and off-diagonal `off`
    /// (length n − 1). Fails unless every row is strictly diagonally dominant.
    pub fn new(diag: &[f64], off: &[f64]) -> Result<Self, SplineError> {
        let n = diag.len();
        if n == 0 {
            return Err(SplineError::NoKnots);
        }
        if off.len() != n - 1 {
            return Err(SplineError::Length {
                what: "tridiagonal off-diagonal",
                expected: n - 1,
                got: off.len(),
            });
        }
        for i in 0..n {
            let left = if i > 0 { off[i - 1].abs() } else { 0.0 };
            let right = if i + 1 < n { off[i].abs() } else { 0.0 };
            // Tested as `a > b` and negated so that NaN entries are rejected too.
            let dominant = diag[i].abs() > left + right;
            if !dominant {
                return Err(SplineError::NotDiagonallyDominant(i));
            }
        }
        let mut mult = vec![0.0; n];
        let mut inv_pivot = vec![0.0; n];
        let mut pivot = diag[0];
        inv_pivot[0] = 1.0 / pivot;
        for i in 1..n {
            mult[i] = off[i - 1] / pivot;
            pivot = diag[i] - mult[i] * off[i - 1];
            inv_pivot[i] = 1.0 / pivot;
        }
        Ok(Self {
            off: off.to_vec(),
            mult,
            inv_pivot,
        })
    }

    /// Order n of the matrix.
    pub fn len(&self) -> usize {
        self.inv_pivot.len()
    }

    /// Always false: a factor has at least one row.
    pub fn is_empty(&self) -> bool {
        self.inv_pivot.is_empty()
    }

    /// Overwrites `rhs` (length n) with the solution x of A x = rhs. The matrix is symmetric,
    /// so this is also the transposed solve Aᵀ x = rhs that adjoint computations need.
    pub fn solve_in_place(&self, rhs: &mut [f64]) -> Result<(), SplineError> {
        let n = self.len();
        if rhs.len() != n {
            return Err(SplineError::Length {
                what: "tridiagonal right-hand side",
                expected: n,
                got: rhs.len(),
            });
        }
        for i in 1..n {
            rhs[i] -= self.mult[i] * rhs[i - 1];
        }
        rhs[n - 1] *= self.inv_pivot[n - 1];
        for i in (0..n - 1).rev() {
            rhs[i] = (rhs[i] - self.off[i] * rhs[i + 1]) * self.inv_pivot[i];
        }
        Ok(())
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] with `n` points (exact for polynomials of degree
/// ≤ 2n − 1). Nodes ascending. Newton's method on the three-term recurrence converges to machine
/// precision from the standard Chebyshev-like initial guesses.
pub fn gauss_legendre(n: usize) -> Result<Vec<(f64, f64)>, SplineError> {
    if n == 0 || n > MAX_POINTS_PER_INTERVAL {
        return Err(SplineError::QuadraturePoints(n));
    }
    let nf = n as f64;
    let mut rule = vec![(0.0, 0.0); n];
    for i in 0..n.div_ceil(2) {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre_with_derivative(n, x);
            dp = d;
            let dx = p / d;
            x -= dx;
            if dx.abs() <= 1e-16 {
                break;
            }
        }
        // Refresh the derivative at the converged node for the weight.
        let (_, d) = legendre_with_derivative(n, x);
        if d.is_finite() {
            dp = d;
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        rule[i] = (-x, w);
        rule[n - 1 - i] = (x, w);
    }
    if n % 2 == 1 {
        // The middle node is exactly 0 by symmetry; remove the Newton residue.
        rule[n / 2].0 = 0.0;
    }
    Ok(rule)
}

/// (P_n(x), P_n'(x)) by the Bonnet recurrence.
fn legendre_with_derivative(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    (p1, nf * (x * p1 - p0) / (x * x - 1.0))
}

/// The immutable part of the input parameterisation for a duration T and N interior knots: the
/// knot grid and the factored moment system. Shared by every channel and every iterate U.
///
/// The moments Mₖ = ü(tₖ), k = 0..N+1, of the clamped spline through knot values yₖ solve
///
/// ```text
///   2M₀ +  M₁             = 6 (y₁ − y₀) / h²                 (u̇(0) = 0)
///    Mₖ₋₁ + 4Mₖ + Mₖ₊₁    = 6 (yₖ₋₁ − 2yₖ + yₖ₊₁) / h²        k = 1..N (C² at tₖ)
///            M_N + 2M_{N+1} = 6 (y_N − y_{N+1}) / h²            (u̇(T) = 0)
/// ```
///
/// with y₀ = y_{N+1} = 0 and yₖ = U_k: a symmetric, strictly diagonally dominant tridiagonal
/// system of order N+2 (see [`SymmetricTridiagonal`] for why it is solved without pivoting).
#[derive(Debug, Clone, PartialEq)]
pub struct SplineBasis {
    t_final: f64,
    n: usize,
    h: f64,
    inv_h: f64,
    moments: SymmetricTridiagonal,
}

impl SplineBasis {
    /// Basis for duration `t_final` (s, positive, finite) and `knots` = N ≥ 1 interior knots.
    pub fn new(t_final: f64, knots: usize) -> Result<Self, SplineError> {
        if !(t_final.is_finite() && t_final > 0.0) {
            return Err(SplineError::InvalidDuration(t_final));
        }
        if knots == 0 {
            return Err(SplineError::NoKnots);
        }
        let order = knots + 2;
        let mut diag = vec![4.0; order];
        diag[0] = 2.0;
        diag[order - 1] = 2.0;
        let off = vec![1.0; order - 1];
        let moments = SymmetricTridiagonal::new(&diag, &off)?;
        let h = t_final / (knots as f64 + 1.0);
        Ok(Self {
            t_final,
            n: knots,
            h,
            inv_h: 1.0 / h,
            moments,
        })
    }

    /// Duration T (s).
    pub fn t_final(&self) -> f64 {
        self.t_final
    }

    /// Number N of interior knots (unknowns per channel).
    pub fn knot_count(&self) -> usize {
        self.n
    }

    /// Knot spacing h = T/(N+1) (s).
    pub fn spacing(&self) -> f64 {
        self.h
    }

    /// Time (s) of knot k in thesis numbering, k = 0..N+1 (t₀ = 0, t_{N+1} = T); larger k give
    /// k·h beyond T.
    pub fn knot_time(&self, k: usize) -> f64 {
        if k == self.n + 1 {
            // Exactly T, not (N+1)·h with its rounding.
            self.t_final
        } else {
            k as f64 * self.h
        }
    }

    /// Times (s) of the N interior knots, in the order of the unknowns.
    pub fn interior_knot_times(&self) -> Vec<f64> {
        (1..=self.n).map(|k| self.knot_time(k)).collect()
    }

    /// The factored moment system (order N+2; see the type's documentation).
    pub fn moment_system(&self) -> &SymmetricTridiagonal {
        &self.moments
    }

    /// Overwrites `rhs` (length N+2) with the moments solving the clamped-spline system for that
    /// right-hand side (1/s² times the units of u).
    pub fn solve_moments(&self, rhs: &mut [f64]) -> Result<(), SplineError> {
        self.moments.solve_in_place(rhs)
    }

    /// The spline of one channel through the knot values `values` (length N; units of u).
    pub fn spline(&self, values: &[f64]) -> Result<Spline, SplineError> {
        Spline::new(self, values)
    }

    /// The cardinal spline φ_{k+1} of unknown `k` (0-based): the spline with value 1 at knot
    /// t_{k+1} and 0 at every other knot. Every input is u = Σₖ Uₖ φₖ₊₁.
    pub fn cardinal_spline(&self, k: usize) -> Result<Spline, SplineError> {
        if k >= self.n {
            return Err(SplineError::KnotIndex {
                index: k,
                knots: self.n,
            });
        }
        let mut values = vec![0.0; self.n];
        values[k] = 1.0;
        Spline::new(self, &values)
    }

    /// φ_{k+1}(t) for unknown `k` (0-based), dimensionless. Builds the cardinal spline (O(N)) on
    /// every call: for many evaluations use [`Self::cardinal_spline`].
    pub fn cardinal(&self, k: usize, t: f64) -> Result<f64, SplineError> {
        Ok(self.cardinal_spline(k)?.eval(t).u)
    }

    /// Gauss–Legendre nodes (t in s, weight in s) on every knot interval, `points_per_interval`
    /// per interval, interval by interval in increasing t: (N+1)·points_per_interval entries.
    /// Σ w·f(t) is exact for f polynomial of degree ≤ 2·points_per_interval − 1 on each
    /// interval. [`Self::adjoint_from_samples`] takes g at exactly these nodes, in this order.
    pub fn quadrature_nodes(
        &self,
        points_per_interval: usize,
    ) -> Result<Vec<(f64, f64)>, SplineError> {
        let rule = gauss_legendre(points_per_interval)?;
        let half = 0.5 * self.h;
        let mut nodes = Vec::with_capacity((self.n + 1) * points_per_interval);
        for j in 0..=self.n {
            let left = self.knot_time(j);
            for &(x, w) in &rule {
                nodes.push((left + half * (1.0 + x), half * w));
            }
        }
        Ok(nodes)
    }

    /// Number of quadrature nodes for `points_per_interval` points per interval.
    pub fn quadrature_node_count(&self, points_per_interval: usize) -> usize {
        (self.n + 1) * points_per_interval
    }

    /// The adjoint of U ↦ u_U for one channel: `out[k]` = ∫₀ᵀ g(t) φ_{k+1}(t) dt (units of g·s),
    /// with g given at the nodes of [`Self::quadrature_nodes`] (same `points_per_interval`, same
    /// order). Exact when g is a polynomial of degree ≤ 2·points_per_interval − 4 on each
    /// interval. Hence ∂J/∂U_k when g = ∂H/∂u (thesis eq. 3.17) — the exact gradient of the
    /// discretised problem, without the thesis's approximation (3.24).
    pub fn adjoint_from_samples(
        &self,
        points_per_interval: usize,
        samples: &[f64],
        out: &mut [f64],
    ) -> Result<(), SplineError> {
        self.adjoint_from_samples_multi(1, points_per_interval, samples, out)
    }

    /// Multi-channel [`Self::adjoint_from_samples`]: `samples[node * m + c]` is g_c at quadrature
    /// node `node`; `out[k * m + c]` (knot-major, N×m) receives ∫ g_c φ_{k+1} dt.
    pub fn adjoint_from_samples_multi(
        &self,
        channels: usize,
        points_per_interval: usize,
        samples: &[f64],
        out: &mut [f64],
    ) -> Result<(), SplineError> {
        let rule = gauss_legendre(points_per_interval)?;
        let nodes = self.quadrature_node_count(points_per_interval);
        check_len("adjoint samples", nodes * channels, samples.len())?;
        check_len("adjoint output", self.n * channels, out.len())?;
        let mut work = AdjointWork::new(self.n);
        let half = 0.5 * self.h;
        for c in 0..channels {
            work.clear();
            for j in 0..=self.n {
                let mut mu = [0.0; 4];
                for (q, &(x, w)) in rule.iter().enumerate() {
                    let s = half * (1.0 + x);
                    let gw = samples[(j * points_per_interval + q) * channels + c] * half * w;
                    accumulate_monomials(&mut mu, s, gw);
                }
                work.add_interval(j, mu, self.h);
            }
            self.finish_adjoint(&mut work, |k, v| out[k * channels + c] = v)?;
        }
        Ok(())
    }

    /// The adjoint of U ↦ u_U for one channel with g as a closure of t (s): `out[k]` =
    /// ∫₀ᵀ g(t) φ_{k+1}(t) dt by Gauss–Legendre with `points_per_interval` points on each knot
    /// interval (exact for g polynomial of degree ≤ 2·points_per_interval − 4 per interval).
    pub fn adjoint<G: FnMut(f64) -> f64>(
        &self,
        mut g: G,
        points_per_interval: usize,
        out: &mut [f64],
    ) -> Result<(), SplineError> {
        let rule = gauss_legendre(points_per_interval)?;
        check_len("adjoint output", self.n, out.len())?;
        let mut work = AdjointWork::new(self.n);
        let half = 0.5 * self.h;
        for j in 0..=self.n {
            let left = self.knot_time(j);
            let mut mu = [0.0; 4];
            for &(x, w) in &rule {
                let s = half * (1.0 + x);
                accumulate_monomials(&mut mu, s, g(left + s) * half * w);
            }
            work.add_interval(j, mu, self.h);
        }
        self.finish_adjoint(&mut work, |k, v| out[k] = v)
    }

    /// Composite Gauss–Legendre nodes (t in s, weight in s): every knot interval split into
    /// `panels` equal panels with `points` nodes each, interval by interval, panel by panel, in
    /// increasing t. For integrands that oscillate faster than the knot spacing (∂H/∂u on a
    /// coarse grid), where one high-order rule per interval would need too many points.
    pub fn composite_nodes(
        &self,
        panels: usize,
        points: usize,
    ) -> Result<Vec<(f64, f64)>, SplineError> {
        let rule = gauss_legendre(points)?;
        let panels = panels.max(1);
        let width = self.h / panels as f64;
        let mut nodes = Vec::with_capacity((self.n + 1) * panels * points);
        for j in 0..=self.n {
            let left = self.knot_time(j);
            for p in 0..panels {
                for &(x, w) in &rule {
                    nodes.push((left + width * (p as f64 + 0.5 * (1.0 + x)), 0.5 * width * w));
                }
            }
        }
        Ok(nodes)
    }

    /// [`Self::adjoint_from_samples_multi`] for samples at [`Self::composite_nodes`] (same
    /// `panels` and `points`): `samples[node * m + c]`; `out[k * m + c]` = ∫ g_c φ_{k+1} dt.
    pub fn adjoint_from_composite_samples(
        &self,
        channels: usize,
        panels: usize,
        points: usize,
        samples: &[f64],
        out: &mut [f64],
    ) -> Result<(), SplineError> {
        let rule = gauss_legendre(points)?;
        let panels = panels.max(1);
        let per_interval = panels * points;
        check_len(
            "adjoint samples",
            (self.n + 1) * per_interval * channels,
            samples.len(),
        )?;
        check_len("adjoint output", self.n * channels, out.len())?;
        let width = self.h / panels as f64;
        let mut work = AdjointWork::new(self.n);
        for c in 0..channels {
            work.clear();
            for j in 0..=self.n {
                let mut mu = [0.0; 4];
                for p in 0..panels {
                    for (q, &(x, w)) in rule.iter().enumerate() {
                        let s = width * (p as f64 + 0.5 * (1.0 + x));
                        let node = j * per_interval + p * points + q;
                        accumulate_monomials(
                            &mut mu,
                            s,
                            samples[node * channels + c] * 0.5 * width * w,
                        );
                    }
                }
                work.add_interval(j, mu, self.h);
            }
            self.finish_adjoint(&mut work, |k, v| out[k * channels + c] = v)?;
        }
        Ok(())
    }

    /// Pulls the moment adjoints back through the moment solve and the right-hand-side map onto
    /// the knot values, then hands the N interior ones to `store`.
    fn finish_adjoint(
        &self,
        work: &mut AdjointWork,
        mut store: impl FnMut(usize, f64),
    ) -> Result<(), SplineError> {
        // M = A⁻¹ (6/h²) L y  ⇒  ȳ += (6/h²) Lᵀ A⁻ᵀ M̄, and Aᵀ = A.
        self.moments.solve_in_place(&mut work.m_bar)?;
        let scale = 6.0 * self.inv_h * self.inv_h;
        let last = self.n + 1;
        let lam = &work.m_bar;
        let y_bar = &mut work.y_bar;
        // Transpose of the rows of L: row 0 = (−1, 1), rows k = (1, −2, 1), row N+1 = (1, −1).
        y_bar[0] -= scale * lam[0];
        y_bar[1] += scale * lam[0];
        for r in 1..last {
            y_bar[r - 1] += scale * lam[r];
            y_bar[r] -= 2.0 * scale * lam[r];
            y_bar[r + 1] += scale * lam[r];
        }
        y_bar[last - 1] += scale * lam[last];
        y_bar[last] -= scale * lam[last];
        // y₀ and y_{N+1} are fixed at zero, so only the interior adjoints are gradients.
        for k in 0..self.n {
            store(k, y_bar[k + 1]);
        }
        Ok(())
    }

    /// Knot values (length `new_knots`) of this basis's spline through `values` (length N)
    /// sampled at the `new_knots` uniform interior knots of a refined basis on the same T (thesis
    /// §3.2.4, adding knots). When the old knots are a subset of the new ones (new_knots + 1 a
    /// multiple of N + 1, e.g. 2N+1: the midpoints added) the new spline is identical to the old
    /// one, since the old spline is a clamped C² cubic spline on the finer knots too; otherwise it
    /// differs by the interpolation error.
    pub fn prolong(&self, values: &[f64], new_knots: usize) -> Result<Vec<f64>, SplineError> {
        self.spline(values)?.prolong(new_knots)
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), SplineError> {
    if expected == got {
        Ok(())
    } else {
        Err(SplineError::Length {
            what,
            expected,
            got,
        })
    }
}

/// μ_p += w sᵖ, p = 0..3.
#[inline]
fn accumulate_monomials(mu: &mut [f64; 4], s: f64, w: f64) {
    mu[0] += w;
    mu[1] += w * s;
    mu[2] += w * s * s;
    mu[3] += w * s * s * s;
}

/// Adjoints of the knot values and moments while pulling ∫ g u back onto U.
struct AdjointWork {
    y_bar: Vec<f64>,
    m_bar: Vec<f64>,
}

impl AdjointWork {
    fn new(n: usize) -> Self {
        Self {
            y_bar: vec![0.0; n + 2],
            m_bar: vec![0.0; n + 2],
        }
    }

    fn clear(&mut self) {
        self.y_bar.fill(0.0);
        self.m_bar.fill(0.0);
    }

    /// Adds the adjoint of interval j's contribution a μ₀ + b μ₁ + c μ₂ + d μ₃ to ∫ g u, where
    /// μ_p = ∫ g sᵖ ds over the interval and (a, b, c, d) are [`Piece`]'s coefficients as linear
    /// functions of (yⱼ, yⱼ₊₁, Mⱼ, Mⱼ₊₁).
    fn add_interval(&mut self, j: usize, mu: [f64; 4], h: f64) {
        let inv_h = 1.0 / h;
        // a = yⱼ; b = (yⱼ₊₁ − yⱼ)/h − h(2Mⱼ + Mⱼ₊₁)/6; c = Mⱼ/2; d = (Mⱼ₊₁ − Mⱼ)/(6h).
        self.y_bar[j] += mu[0] - mu[1] * inv_h;
        self.y_bar[j + 1] += mu[1] * inv_h;
        self.m_bar[j] += -h * mu[1] / 3.0 + 0.5 * mu[2] - mu[3] * inv_h / 6.0;
        self.m_bar[j + 1] += -h * mu[1] / 6.0 + mu[3] * inv_h / 6.0;
    }
}

/// One knot interval's cubic u(s) = a + b s + c s² + d s³ in the local time s = t − tⱼ, with the
/// exact integrals ∫₀^{tⱼ} u (`int1`) and ∫₀^{tⱼ}∫₀^σ u (`int2`) at its left end.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Piece {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    int1: f64,
    int2: f64,
}

impl Piece {
    #[inline]
    fn eval(&self, s: f64) -> SplineValue {
        let Piece {
            a,
            b,
            c,
            d,
            int1,
            int2,
        } = *self;
        SplineValue {
            u: a + s * (b + s * (c + s * d)),
            du: b + s * (2.0 * c + s * 3.0 * d),
            ddu: 2.0 * c + s * 6.0 * d,
            int1: int1 + s * (a + s * (b / 2.0 + s * (c / 3.0 + s * d / 4.0))),
            int2: int2 + s * (int1 + s * (a / 2.0 + s * (b / 6.0 + s * (c / 12.0 + s * d / 20.0)))),
        }
    }
}

/// The value of one channel at a time t, with its derivatives and integrals from 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SplineValue {
    /// u(t) (units of u; rad/s² for a joint acceleration).
    pub u: f64,
    /// u̇(t) (units of u per s).
    pub du: f64,
    /// ü(t) (units of u per s²); piecewise linear, continuous.
    pub ddu: f64,
    /// ∫₀ᵗ u (units of u·s; the joint rate for a start at rest).
    pub int1: f64,
    /// ∫₀ᵗ∫₀ˢ u (units of u·s²; the joint angle change for a start at rest).
    pub int2: f64,
}

/// One channel's spline for one set of knot values: the N+1 interval cubics, built once per U,
/// evaluated in O(1) without allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    t_final: f64,
    n: usize,
    h: f64,
    inv_h: f64,
    /// Moments Mₖ = ü(tₖ), k = 0..N+1; also the solve's workspace.
    moments: Vec<f64>,
    pieces: Vec<Piece>,
    /// ∫₀ᵀ u and ∫₀ᵀ∫₀ˢ u, for the continuation past T.
    end_int1: f64,
    end_int2: f64,
}

impl Spline {
    /// The spline on `basis` through `values` (length N; units of u).
    pub fn new(basis: &SplineBasis, values: &[f64]) -> Result<Self, SplineError> {
        let mut spline = Self {
            t_final: basis.t_final,
            n: basis.n,
            h: basis.h,
            inv_h: basis.inv_h,
            moments: vec![0.0; basis.n + 2],
            pieces: vec![Piece::default(); basis.n + 1],
            end_int1: 0.0,
            end_int2: 0.0,
        };
        spline.set_values(basis, values)?;
        Ok(spline)
    }

    /// Rebuilds this spline in place for new knot values (length N), without allocating.
    /// `basis` must be the (T, N) the spline was built on.
    pub fn set_values(&mut self, basis: &SplineBasis, values: &[f64]) -> Result<(), SplineError> {
        if basis.n != self.n || basis.t_final.to_bits() != self.t_final.to_bits() {
            return Err(SplineError::BasisMismatch);
        }
        check_len("spline knot values", self.n, values.len())?;
        self.set_from_fn(basis, |k| values[k])
    }

    /// Rebuilds from the knot value of unknown k given by `value(k)`, k = 0..N; the caller has
    /// checked that `basis` matches.
    fn set_from_fn(
        &mut self,
        basis: &SplineBasis,
        value: impl Fn(usize) -> f64,
    ) -> Result<(), SplineError> {
        let n = self.n;
        // Thesis numbering: y₀ = y_{N+1} = 0 are the fixed end values.
        let y = |k: usize| -> f64 {
            if k == 0 || k == n + 1 {
                0.0
            } else {
                value(k - 1)
            }
        };
        let scale = 6.0 * self.inv_h * self.inv_h;
        self.moments[0] = scale * (y(1) - y(0));
        for k in 1..=n {
            self.moments[k] = scale * (y(k - 1) - 2.0 * y(k) + y(k + 1));
        }
        self.moments[n + 1] = scale * (y(n) - y(n + 1));
        basis.moments.solve_in_place(&mut self.moments)?;

        let h = self.h;
        let mut int1 = 0.0;
        let mut int2 = 0.0;
        for j in 0..=n {
            let (m0, m1) = (self.moments[j], self.moments[j + 1]);
            let (y0, y1) = (y(j), y(j + 1));
            let piece = Piece {
                a: y0,
                b: (y1 - y0) * self.inv_h - h * (2.0 * m0 + m1) / 6.0,
                c: 0.5 * m0,
                d: (m1 - m0) * self.inv_h / 6.0,
                int1,
                int2,
            };
            self.pieces[j] = piece;
            let end = piece.eval(h);
            int1 = end.int1;
            int2 = end.int2;
        }
        self.end_int1 = int1;
        self.end_int2 = int2;
        Ok(())
    }

    /// Duration T (s).
    pub fn t_final(&self) -> f64 {
        self.t_final
    }

    /// Number N of interior knots.
    pub fn knot_count(&self) -> usize {
        self.n
    }

    /// Moments Mₖ = ü(tₖ), k = 0..N+1 (units of u per s²).
    pub fn moments(&self) -> &[f64] {
        &self.moments
    }

    /// Value, derivatives and integrals at `t` (s). O(1): the interval is ⌊t/h⌋. For t < 0 all
    /// are zero; for t > T, u = u̇ = ü = 0, ∫u = ∫₀ᵀu and ∫∫u grows linearly (the zero
    /// continuation). A NaN t gives NaN values.
    #[inline]
    pub fn eval(&self, t: f64) -> SplineValue {
        if t < 0.0 {
            return SplineValue::default();
        }
        if t > self.t_final {
            return SplineValue {
                u: 0.0,
                du: 0.0,
                ddu: 0.0,
                int1: self.end_int1,
                int2: self.end_int2 + self.end_int1 * (t - self.t_final),
            };
        }
        // `as usize` saturates (NaN → 0), and t ≤ T keeps the index ≤ N+1 before the clamp.
        let j = ((t * self.inv_h) as usize).min(self.n);
        self.pieces[j].eval(t - j as f64 * self.h)
    }

    /// Evaluates interval `j`'s cubic (j = 0..N, the interval [tⱼ, tⱼ₊₁]) at `t` (s), even outside
    /// that interval — for one-sided limits at knots. None if j > N.
    pub fn eval_on_interval(&self, j: usize, t: f64) -> Option<SplineValue> {
        self.pieces
            .get(j)
            .map(|piece| piece.eval(t - j as f64 * self.h))
    }

    /// Values of this spline at `new_knots` uniform interior knots on the same T: the knot values
    /// of a refined (or coarsened) parameterisation (thesis §3.2.4).
    pub fn prolong(&self, new_knots: usize) -> Result<Vec<f64>, SplineError> {
        if new_knots == 0 {
            return Err(SplineError::NoKnots);
        }
        let h_new = self.t_final / (new_knots as f64 + 1.0);
        Ok((1..=new_knots)
            .map(|k| self.eval(k as f64 * h_new).u)
            .collect())
    }
}

/// The m input channels of a task (one per moving joint) on one shared basis.
#[derive(Debug, Clone, PartialEq)]
pub struct InputSplines {
    basis: SplineBasis,
    channels: Vec<Spline>,
}

impl InputSplines {
    /// Splines through knot-major values (`values[k * m + c]` = channel c at knot t_{k+1}); the
    /// channel count m = values.len() / N must be a positive integer.
    pub fn from_values(basis: SplineBasis, values: &[f64]) -> Result<Self, SplineError> {
        let n = basis.n;
        if values.is_empty() || !values.len().is_multiple_of(n) {
            return Err(SplineError::NotMultipleOfKnots {
                len: values.len(),
                knots: n,
            });
        }
        let m = values.len() / n;
        let zeros = vec![0.0; n];
        let mut channels = Vec::with_capacity(m);
        for _ in 0..m {
            channels.push(Spline::new(&basis, &zeros)?);
        }
        let mut splines = Self { basis, channels };
        splines.set_values(values)?;
        Ok(splines)
    }

    /// `channels` channels that are identically zero.
    pub fn zeros(basis: SplineBasis, channels: usize) -> Result<Self, SplineError> {
        let values = vec![0.0; basis.n * channels];
        Self::from_values(basis, &values)
    }

    /// Rebuilds every channel for new knot-major values (length N·m) without allocating.
    pub fn set_values(&mut self, values: &[f64]) -> Result<(), SplineError> {
        let n = self.basis.n;
        let m = self.channels.len();
        check_len("input knot values", n * m, values.len())?;
        for (c, spline) in self.channels.iter_mut().enumerate() {
            spline.set_from_fn(&self.basis, |k| values[k * m + c])?;
        }
        Ok(())
    }

    /// The shared basis.
    pub fn basis(&self) -> &SplineBasis {
        &self.basis
    }

    /// Number m of channels.
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }

    /// Channel `c`'s spline, if c < m.
    pub fn channel(&self, c: usize) -> Option<&Spline> {
        self.channels.get(c)
    }

    /// All channels' splines.
    pub fn channels(&self) -> &[Spline] {
        &self.channels
    }

    /// u(t) of every channel into `u` (length m).
    #[inline]
    pub fn eval_into(&self, t: f64, u: &mut [f64]) -> Result<(), SplineError> {
        check_len("input values", self.channels.len(), u.len())?;
        for (slot, spline) in u.iter_mut().zip(&self.channels) {
            *slot = spline.eval(t).u;
        }
        Ok(())
    }

    /// Every channel's full [`SplineValue`] at t into `out` (length m).
    #[inline]
    pub fn eval_all_into(&self, t: f64, out: &mut [SplineValue]) -> Result<(), SplineError> {
        check_len("spline values", self.channels.len(), out.len())?;
        for (slot, spline) in out.iter_mut().zip(&self.channels) {
            *slot = spline.eval(t);
        }
        Ok(())
    }

    /// The rest-to-rest joint motion driven by these accelerations from `q_start` (rad, length m):
    /// q_r(t) = q_start + ∫∫u, q̇_r = ∫u, q̈_r = u, each into a slice of length m.
    pub fn joint_motion_into(
        &self,
        t: f64,
        q_start: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
        qdd: &mut [f64],
    ) -> Result<(), SplineError> {
        let m = self.channels.len();
        check_len("start angles", m, q_start.len())?;
        check_len("joint angles", m, q.len())?;
        check_len("joint rates", m, qd.len())?;
        check_len("joint accelerations", m, qdd.len())?;
        for c in 0..m {
            let v = self.channels[c].eval(t);
            q[c] = q_start[c] + v.int2;
            qd[c] = v.int1;
            qdd[c] = v.u;
        }
        Ok(())
    }

    /// Knot-major values (new_knots × m) of these inputs at `new_knots` refined knots on the
    /// same T (see [`Spline::prolong`]).
    pub fn prolong(&self, new_knots: usize) -> Result<Vec<f64>, SplineError> {
        let m = self.channels.len();
        let mut out = vec![0.0; new_knots * m];
        for (c, spline) in self.channels.iter().enumerate() {
            for (k, v) in spline.prolong(new_knots)?.into_iter().enumerate() {
                out[k * m + c] = v;
            }
        }
        Ok(out)
    }
}

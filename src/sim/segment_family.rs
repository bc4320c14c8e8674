//! The Biot–Savart field of a long polyline whose segments repeat with a linear drift (a printed
//! spiral's turns), summed by a discrete Gauss quadrature over the repeats instead of segment by
//! segment (README "Field models"; the pattern of [`super::solenoid`]).
//!
//! **Families.** A run of the polyline is a *family* of `n` members of `m` segments each when
//! every vertex of member `t` is `v_j(t) = v_j(0) + t·d_j` (`j = 0…m`, `t = 0…n−1`, member `t`'s
//! last vertex being member `t+1`'s first): constant differences between successive turns.
//! [`PolylineQuadrature::new`] finds the families in the vertex list (greedily, the period
//! `m ≤ 8` that covers most segments, at least 6 members, differences constant to 1e-12 of the
//! track's size); every other segment is summed exactly. For a square spiral of `T` turns per
//! layer this gives one family of `T − 1` turns per layer (the differences are
//! `pitch·(dir_q + dir_{q+1})` per vertex) and about ten exact segments (the first side, the
//! innermost sides, the via, the closing feed).
//!
//! **Quadrature.** The family's field `F(t) = Σ_segments B_seg(v(t))` is analytic in `t` except
//! where `|P − X(t, s)|² = 0` for a point `X(t, s) = (1 − s) v_j(t) + s v_{j+1}(t)`, `s ∈ [0, 1]`,
//! of a segment. Writing `t = u + i w`, such a `t` has `|w| = |P − X(u, s)|/|∂X/∂t|` with
//! `|∂X/∂t| ≤ V = max_j |d_j|`, and `|X(u, s) − c| ≤ R + |u − ū| V` with `c`, `R` the centre and
//! radius of the middle member `ū = (n−1)/2`. In `τ = (t − ū)/ū = x + i y`, for a family in a
//! plane (height `h` of `P` over it, in-plane distance `D` of `P` beyond `R` from `c`):
//! `y² ≥ η² + max(0, δ − |x|)²`, `η = h/(V ū)`, `δ = D/(V ū)`, so the Bernstein-ellipse
//! semi-axis `A = (|τ − 1| + |τ + 1|)/2 ≥ max(√(1 + y²), |τ|)` of every singularity is at least
//! `max(√(1 + η²), √(η² + δ²/2))`, and `ρ_B = A + √(A² − 1)` ([`super::discrete_gauss`]);
//! otherwise `|x| + |y| ≥ (|P − c| − R)/(V ū)` gives `ρ_B ≥ r + √(r² − 1)`,
//! `r = (|P − c| − R)/(√2 V ū)`. The sum over the members is
//! then the M-point Gauss rule of the discrete measure on `0…n−1` with `ρ_B^(−2M) ≤ 1e-15`
//! (M = 2…20), evaluated at members with fractional `t`; where no rule reaches that (within
//! about one family width of the track, and in its plane) the members are summed exactly. A rule
//! is used only for `ρ_B ≥ e^(34.5/40) ≈ 2.4`, i.e. `A ≥ 1.4`, which puts `P` at least about
//! `0.9 V ū` (1 cm for Anser) from every member, real or fractional: the members at the nodes
//! need no test for a point on the wire.
//!
//! **Accuracy and cost.** Against the exact segment sum ([`super::spiral::polyline_field`]) the
//! field and the gradient agree to better than 1e-12 of |B| (|∇B|) at random points above, below,
//! beside and in the plane of the board and 10 m away (`tests/field_models.rs`,
//! `spiral_quadrature_matches_the_exact_segment_sum`; measured worst 1.3e-13 and 3.9e-13 within
//! 1 m; metres away the exact sum itself keeps only about 12 digits). Above the Anser board at
//! 50–550 mm each family takes 9 down to 4 nodes: 2·4·(4…9) + 10 = 42–82 segments instead of 203,
//! one square root per vertex (README "Speed"). The members and the exact segments are evaluated
//! four at a time ([`super::member_lanes`]), so the cost goes by chunks of four nodes: at the
//! paper's test volume 29 % of the families' evaluations take one chunk, 70 % two, 1 % three.
//! A family whose members lie in one plane with every segment along one of two perpendicular
//! directions (a square spiral's) is summed in that board's frame, where most terms vanish
//! ([`super::rectilinear_lanes`]; about a third fewer multiplications a segment).

use super::discrete_gauss::{DiscreteRule, pick_rule, rules_below, semi_axis_thresholds};
use super::member_lanes::{
    LaneRule, SegmentLanes, members_sum, members_sum_and_axis_gradient, segments_sum,
    segments_sum_and_axis_gradient,
};
use super::rectilinear_lanes::{
    RectilinearRule, rectilinear_sum, rectilinear_sum_and_axis_gradient,
};
use super::spiral::{polyline_sum, polyline_sum_and_axis_gradient, polyline_sum_and_gradient};
use glam::{DMat3, DVec3};
use std::sync::Arc;

/// The longest period (segments per member) looked for.
const MAX_PERIOD: usize = 8;

/// The fewest members a family needs (fewer are summed exactly).
const MIN_MEMBERS: usize = 6;

/// The node counts available; a point that needs more is summed exactly.
const NODE_COUNTS: [usize; 15] = [2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 16, 18, 20];

/// `ln(1e15)`: the error target of the quadrature is `ρ_B^(−2M) ≤ 1e-15` (a family's field can be
/// a hundred times the whole track's far away, where the four sides' fields cancel).
const LN_TARGET: f64 = 34.538_776_394_910_684;

/// Constant differences hold to this fraction of the track's size.
const RELATIVE_TOLERANCE: f64 = 1e-12;

/// A rectilinear family's sides run along its board's directions to this fraction of
/// [`RELATIVE_TOLERANCE`] ([`super::rectilinear_lanes`]).
const RECTILINEAR_TOLERANCE_FRACTION: f64 = 0.01;

/// One family: `members` copies of an `period`-segment polyline whose vertices drift linearly.
#[derive(Debug, Clone)]
struct Family {
    /// Index of member 0's first vertex in the polyline.
    first: usize,
    /// Segments per member.
    period: usize,
    /// Number of members n.
    members: usize,
    /// Member 0's vertices `v_j(0)` (m), `period + 1` of them.
    base: Vec<DVec3>,
    /// Each vertex's drift `d_j` per member (m).
    step: Vec<DVec3>,
    /// The plane of every member, when they share one: unit normal and `n̂·x` (m).
    plane: Option<(DVec3, f64)>,
    /// Centre (m) of the middle member's vertices.
    centre: DVec3,
    /// Largest distance (m) of a middle member's vertex from `centre`.
    radius: f64,
    /// Rules by [`NODE_COUNTS`] index (only those with M < members).
    rules: Vec<Arc<DiscreteRule>>,
    /// [`semi_axis_thresholds`] of `rules`, and their squares (compared with A²).
    thresholds: Vec<f64>,
    thresholds_sq: Vec<f64>,
    /// `1/(V ū)`: the unit of the bound's η and δ (module docs), m⁻¹.
    inv_half: f64,
    /// `rules` in lanes ([`super::member_lanes`]).
    lanes: Vec<LaneRule>,
    /// `rules` in the board frame, when the family is rectilinear
    /// ([`super::rectilinear_lanes`]: a square spiral's turns); used instead of `lanes`.
    rectilinear: Option<Vec<RectilinearRule>>,
}

impl Family {
    /// Vertex `j` of member `t` (fractional `t` for the quadrature's nodes).
    #[inline]
    fn vertex(&self, j: usize, t: f64) -> DVec3 {
        self.base[j] + self.step[j] * t
    }

    /// The rule to use at `p`: `Some(index into rules)` or `None` for the exact sum. From the
    /// two lower bounds of the module docs on the Bernstein parameter of the singularities.
    fn rule_for(&self, p: DVec3) -> Option<usize> {
        if self.rules.is_empty() {
            return None;
        }
        // The semi-axis A of the module docs (compared with the rules' thresholds on A, so
        // neither ρ_B nor A's square root is needed in the plane).
        let a = match self.plane {
            Some((n, off)) => {
                // η: height over the plane, δ: in-plane distance beyond the middle member, both
                // in units of V ū; every singularity has A = (|τ − 1| + |τ + 1|)/2 at least this.
                let dz = n.dot(p) - off;
                let eta = dz.abs() * self.inv_half;
                let delta =
                    ((p - n * dz).distance(self.centre) - self.radius).max(0.0) * self.inv_half;
                let a2 = (1.0 + eta * eta).max(eta * eta + 0.5 * delta * delta);
                return pick_rule(&self.thresholds_sq, a2);
            }
            None => {
                (p.distance(self.centre) - self.radius) * self.inv_half / std::f64::consts::SQRT_2
            }
        };
        pick_rule(&self.thresholds, a)
    }
}

/// A polyline (m) prepared for fast Biot–Savart sums: its families (module docs) and the
/// vertex ranges summed exactly. Built once per coil; evaluation allocates nothing.
#[derive(Debug, Clone)]
pub struct PolylineQuadrature {
    vertices: Vec<DVec3>,
    families: Vec<Family>,
    /// Vertex index ranges `[start, end]` (inclusive) of the segments summed exactly.
    exact: Vec<(usize, usize)>,
    /// The same segments four at a time ([`super::member_lanes`]); `None` when there are none.
    exact_lanes: Option<SegmentLanes>,
}

impl PolylineQuadrature {
    /// The polyline through `vertices` (m), its families found as in the module docs.
    pub fn new(vertices: Vec<DVec3>) -> Self {
        let nseg = vertices.len().saturating_sub(1);
        let size = vertices.iter().map(|v| v.length()).fold(0.0, f64::max);
        let tol = RELATIVE_TOLERANCE * size.max(f64::MIN_POSITIVE);
        let mut families = Vec::new();
        let mut exact = Vec::new();
        let mut exact_start = 0;
        let mut k = 0;
        while k < nseg {
            let mut best: Option<(usize, usize)> = None;
            for m in 1..=MAX_PERIOD {
                if k + MIN_MEMBERS * m > nseg {
                    break;
                }
                let n = run_length(&vertices, k, m, tol);
                if n >= MIN_MEMBERS && best.is_none_or(|(bm, bn)| n * m > bm * bn) {
                    best = Some((m, n));
                }
            }
            match best {
                Some((m, n)) => {
                    if exact_start < k {
                        exact.push((exact_start, k));
                    }
                    families.push(family(&vertices, k, m, n, tol));
                    k += m * n;
                    exact_start = k;
                }
                None => k += 1,
            }
        }
        if exact_start < nseg {
            exact.push((exact_start, nseg));
        }
        let segments: Vec<(DVec3, DVec3)> = exact
            .iter()
            .flat_map(|&(s, e)| (s..e).map(|k| (vertices[k], vertices[k + 1])))
            .collect();
        let exact_lanes = (!segments.is_empty()).then(|| SegmentLanes::new(&segments));
        Self {
            vertices,
            families,
            exact,
            exact_lanes,
        }
    }

    /// The polyline's vertices (m).
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// `(families, segments in families, segments summed exactly)`, for the docs and tests.
    pub fn structure(&self) -> (usize, usize, usize) {
        let fam: usize = self.families.iter().map(|f| f.period * f.members).sum();
        let ex: usize = self.exact.iter().map(|(a, b)| b - a).sum();
        (self.families.len(), fam, ex)
    }

    /// `Σ_segments (r1 × r2)(a + c)/(a c q)` at `p` (m⁻¹; times `μ0 I/(4π)` it is the field), the
    /// families by quadrature. `None` within 1 µm of a segment.
    #[inline]
    pub fn sum(&self, p: DVec3) -> Option<DVec3> {
        let mut b = match &self.exact_lanes {
            Some(lanes) => segments_sum(lanes, p)?,
            None => DVec3::ZERO,
        };
        for f in &self.families {
            match f.rule_for(p) {
                Some(r) => {
                    b += match &f.rectilinear {
                        Some(rect) => rectilinear_sum(&rect[r], p),
                        None => members_sum(&f.lanes[r], p),
                    }
                }
                None => {
                    let s = f.first;
                    b += polyline_sum::<true>(
                        f.period * f.members + 1,
                        |k| self.vertices[s + k],
                        p,
                    )?;
                }
            }
        }
        Some(b)
    }

    /// [`Self::sum`] and the gradient of its component along the unit vector `n`, `∇(n·B)`
    /// (m⁻²): what a sensor along `n` needs ([`super::spiral`]'s `polyline_sum_and_axis_gradient`),
    /// the families' members four at a time ([`super::member_lanes`]).
    #[inline]
    pub fn sum_and_axis_gradient(&self, p: DVec3, n: DVec3) -> Option<(DVec3, DVec3)> {
        let mut b = DVec3::ZERO;
        let mut gn = DVec3::ZERO;
        let mut add = |(bi, gi): (DVec3, DVec3)| {
            b += bi;
            gn += gi;
        };
        if let Some(lanes) = &self.exact_lanes {
            add(segments_sum_and_axis_gradient(lanes, p, n)?);
        }
        for f in &self.families {
            match f.rule_for(p) {
                Some(r) => add(match &f.rectilinear {
                    Some(rect) => rectilinear_sum_and_axis_gradient(&rect[r], p, n),
                    None => members_sum_and_axis_gradient(&f.lanes[r], p, n),
                }),
                None => {
                    let s = f.first;
                    add(polyline_sum_and_axis_gradient::<true>(
                        f.period * f.members + 1,
                        |k| self.vertices[s + k],
                        p,
                        n,
                    )?);
                }
            }
        }
        Some((b, gn))
    }

    /// How many families are summed in their board frame ([`super::rectilinear_lanes`]).
    pub fn rectilinear_families(&self) -> usize {
        self.families
            .iter()
            .filter(|f| f.rectilinear.is_some())
            .count()
    }

    /// [`Self::sum`] and its gradient `∂/∂p` (m⁻²): the whole 3×3 matrix, member by member (for
    /// checks and the field's gradient; a solve needs only [`Self::sum_and_axis_gradient`]).
    #[inline]
    pub fn sum_and_gradient(&self, p: DVec3) -> Option<(DVec3, DMat3)> {
        let mut b = DVec3::ZERO;
        let mut g = DMat3::ZERO;
        for &(s, e) in &self.exact {
            let (bi, gi) =
                polyline_sum_and_gradient::<true>(e - s + 1, |k| self.vertices[s + k], p)?;
            b += bi;
            g += gi;
        }
        for f in &self.families {
            match f.rule_for(p) {
                Some(r) => {
                    let rule = &f.rules[r];
                    for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
                        let (bi, gi) = polyline_sum_and_gradient::<false>(
                            f.period + 1,
                            |j| f.vertex(j, t),
                            p,
                        )?;
                        b += bi * w;
                        g += gi * w;
                    }
                }
                None => {
                    let s = f.first;
                    let (bi, gi) = polyline_sum_and_gradient::<true>(
                        f.period * f.members + 1,
                        |k| self.vertices[s + k],
                        p,
                    )?;
                    b += bi;
                    g += gi;
                }
            }
        }
        Some((b, g))
    }
}

/// How many members of `m` segments, starting at vertex `k`, follow `v(k + t m + j) =
/// v(k + j) + t (v(k + m + j) − v(k + j))` to within `tol` (at least 1; members must fit).
fn run_length(v: &[DVec3], k: usize, m: usize, tol: f64) -> usize {
    let nseg = v.len() - 1;
    let mut n = 1;
    while k + (n + 1) * m <= nseg {
        let t = n as f64;
        let ok = (0..=m).all(|j| {
            let d = v[k + m + j] - v[k + j];
            (v[k + n * m + j] - (v[k + j] + d * t)).length() <= tol
        });
        if !ok {
            break;
        }
        n += 1;
    }
    n
}

/// The family of `n` members of `m` segments starting at vertex `k`.
fn family(v: &[DVec3], k: usize, m: usize, n: usize, tol: f64) -> Family {
    let base: Vec<DVec3> = v[k..=k + m].to_vec();
    let step: Vec<DVec3> = (0..=m).map(|j| v[k + m + j] - v[k + j]).collect();
    let speed = step
        .iter()
        .map(|d| d.length())
        .fold(0.0, f64::max)
        .max(1e-300);
    let mid = 0.5 * (n - 1) as f64;
    let centre = (0..=m).map(|j| base[j] + step[j] * mid).sum::<DVec3>() / (m + 1) as f64;
    let radius = (0..=m)
        .map(|j| (base[j] + step[j] * mid).distance(centre))
        .fold(0.0, f64::max);
    // The plane: the normal of the two spanning vectors with the largest cross product.
    let spans: Vec<DVec3> = base
        .iter()
        .map(|&b| b - base[0])
        .chain(step.iter().copied())
        .collect();
    let mut normal = DVec3::ZERO;
    for (i, a) in spans.iter().enumerate() {
        for b in &spans[i + 1..] {
            let c = a.cross(*b);
            if c.length_squared() > normal.length_squared() {
                normal = c;
            }
        }
    }
    let rules = rules_below(n, &NODE_COUNTS);
    let thresholds = semi_axis_thresholds(&rules, LN_TARGET);
    let lanes = rules
        .iter()
        .map(|r| LaneRule::new(r, &base, &step))
        .collect();
    let plane = (normal.length_squared() > 0.0)
        .then(|| normal.normalize())
        .filter(|nh| spans.iter().all(|s| nh.dot(*s).abs() <= tol))
        .map(|nh| (nh, nh.dot(base[0])));
    // The board frame takes each side's offset across it from its first vertex, so a side may
    // stray from its direction only by rounding (the generated spirals' vertices, turned by
    // `spiral_angle`, stray by about 1e-17 m): a hundredth of the families' own tolerance.
    let rect_tol = tol * RECTILINEAR_TOLERANCE_FRACTION;
    let rectilinear = plane.and_then(|plane| {
        rules
            .iter()
            .map(|r| RectilinearRule::new(r, &base, &step, n, plane, rect_tol))
            .collect::<Option<Vec<_>>>()
    });
    Family {
        first: k,
        period: m,
        members: n,
        base,
        step,
        plane,
        centre,
        radius,
        thresholds_sq: thresholds.iter().map(|t| t * t).collect(),
        thresholds,
        inv_half: 1.0 / (mid * speed),
        lanes,
        rectilinear,
        rules,
    }
}

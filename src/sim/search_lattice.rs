//! One lattice of the global search ([`super::global_search`]) with everything that depends only on
//! the layout precomputed: at every point in the box, the channels' scaled fields `M(x)` and
//! `(MᵀM)⁻¹`. Scanning it for a measurement `U` is then, per point, `n = (MᵀM)⁻¹ MᵀU` normalised and
//! the residual `|M n − U|²` — about 70 flops, no square root of a distance, no angles (those are
//! computed only for the few local minima that become candidates). The kernel and its storage
//! (`f32` fields, blocks of [`LANES`] points) are in [`super::search_scan`]; its costs differ from
//! the residual summed in `f64` channel by channel by rounding only (about 1e-7 of the signal),
//! so that `solve` without `--init` compares to its recorded answers to 1e-5 mm
//! (`tests/reference.rs`).

use super::direction::angles_from_axis;
use super::forward_model::ForwardModel;
use super::pose::Pose;
pub use super::search_scan::LANES;
use super::search_scan::{INVERSE_ENTRIES, apply_inverse};
use glam::{DMat3, DVec3};

/// Marks a lattice index with no point (outside the box, or where `MᵀM` is singular).
const NO_POINT: u32 = u32::MAX;

/// A lattice with its layout-dependent data precomputed.
#[derive(Clone, Debug)]
pub struct PreparedLattice {
    /// Points per index `(a, b, c)`; the index is `(c · n1 + b) · n0 + a`.
    pub dims: [usize; 3],
    /// Whether the fastest index `a` wraps around (azimuth).
    pub wraps: bool,
    /// Per slot, the position (m).
    positions: Vec<DVec3>,
    n_coils: usize,
    /// Per block of [`LANES`] slots: per coil `fx, fy, fz` ([`LANES`] each).
    fields: Vec<f32>,
    /// Per block of [`LANES`] slots: the entries `xx, xy, xz, yy, yz, zz` of the symmetric
    /// `(MᵀM)⁻¹` ([`LANES`] each).
    inverse: Vec<f64>,
    /// Where the costs go for [`Self::minima`]: the padded array's layout.
    padding: Padding,
}

/// The arrays of one [`PreparedLattice::local_minima`]: the padded costs and the block minima
/// along the first index and along the first two.
#[derive(Default)]
struct Sweep {
    padded: Vec<f64>,
    along_a: Vec<f64>,
    along_b: Vec<f64>,
}

/// The lattice index laid out in an array padded by one cell on every side (see
/// [`PreparedLattice::local_minima`]), computed once per lattice: per measurement, the costs go
/// straight from their slots to their cells, with no pass over the lattice that maps indices to
/// slots, and only the points are swept.
#[derive(Clone, Debug)]
struct Padding {
    /// Cells of the padded array, `(n0 + 2)(n1 + 2)(n2 + 2)`.
    len: usize,
    /// Per slot, its cell.
    cell: Vec<u32>,
    /// Along a wrapping azimuth, per point at either end, its cell and the padding cell beyond
    /// the opposite end that holds its cost.
    wrap: Vec<(u32, u32)>,
    /// The offsets of the 26 neighbours' cells, the two along the fastest index first (the tie
    /// test's order; it does not change which points are minima).
    offsets: [isize; 26],
}

impl Padding {
    fn new(dims: [usize; 3], wraps: bool, slot: &[u32]) -> Self {
        let [n0, n1, n2] = dims;
        let (p0, p1, p2) = (n0 + 2, n1 + 2, n2 + 2);
        let cell_of = |a: usize, b: usize, c: usize| (((c + 1) * p1 + b + 1) * p0 + a + 1) as u32;
        let mut cell = Vec::new();
        let mut wrap = Vec::new();
        for c in 0..n2 {
            for b in 0..n1 {
                for a in 0..n0 {
                    if slot[(c * n1 + b) * n0 + a] == NO_POINT {
                        continue;
                    }
                    let here = cell_of(a, b, c);
                    cell.push(here);
                    if wraps && a == 0 {
                        wrap.push((here, cell_of(n0, b, c)));
                    }
                    if wraps && a + 1 == n0 {
                        wrap.push((here, here - a as u32 - 1));
                    }
                }
            }
        }
        let (s1, s2) = (p0 as isize, (p0 * p1) as isize);
        let mut offsets = [0isize; 26];
        offsets[..2].copy_from_slice(&[-1, 1]);
        let mut i = 2;
        for dc in -1isize..=1 {
            for db in -1isize..=1 {
                if (db, dc) != (0, 0) {
                    for da in -1isize..=1 {
                        offsets[i] = da + db * s1 + dc * s2;
                        i += 1;
                    }
                }
            }
        }
        Self {
            len: p0 * p1 * p2,
            cell,
            wrap,
            offsets,
        }
    }
}

impl PreparedLattice {
    /// Prepares the points `points` (in lattice index order; `None` outside the box).
    pub fn new(
        model: &ForwardModel,
        dims: [usize; 3],
        wraps: bool,
        points: impl Iterator<Item = Option<DVec3>>,
    ) -> Self {
        let n = model.n_coils();
        let mut fields = vec![DVec3::ZERO; n];
        let mut slot = Vec::with_capacity(dims.iter().product());
        let mut positions = Vec::new();
        let mut prepared: Vec<(Vec<DVec3>, DMat3)> = Vec::new();
        for p in points {
            let ok = p.and_then(|p| {
                model.axis_gradients_at(p, &mut fields).ok()?;
                let mut mtm = DMat3::ZERO;
                for f in &fields {
                    mtm += DMat3::from_cols(*f * f.x, *f * f.y, *f * f.z);
                }
                (mtm.determinant().abs() >= 1e-300).then(|| (p, mtm.inverse()))
            });
            match ok {
                Some((p, inv)) => {
                    slot.push(positions.len() as u32);
                    positions.push(p);
                    prepared.push((fields.clone(), inv));
                }
                None => slot.push(NO_POINT),
            }
        }
        let blocks = prepared.len().div_ceil(LANES);
        let mut fields = vec![0.0f32; blocks * 3 * n * LANES];
        let mut inverse = vec![0.0; blocks * INVERSE_ENTRIES * LANES];
        for (s, (f, inv)) in prepared.iter().enumerate() {
            let (block, l) = (s / LANES, s % LANES);
            let fb = &mut fields[block * 3 * n * LANES..][..3 * n * LANES];
            for (k, fk) in f.iter().enumerate() {
                for (c, v) in fk.to_array().into_iter().enumerate() {
                    fb[(3 * k + c) * LANES + l] = v as f32;
                }
            }
            let ib = &mut inverse[block * INVERSE_ENTRIES * LANES..][..INVERSE_ENTRIES * LANES];
            let upper = [
                inv.x_axis.x,
                inv.y_axis.x,
                inv.z_axis.x,
                inv.y_axis.y,
                inv.z_axis.y,
            ];
            for (e, v) in upper.into_iter().chain([inv.z_axis.z]).enumerate() {
                ib[e * LANES + l] = v;
            }
        }
        Self::with_points(dims, wraps, &slot, positions, n, (fields, inverse))
    }

    /// The lattice of `positions` with their data, `slot` giving each lattice index's slot or
    /// [`NO_POINT`].
    fn with_points(
        dims: [usize; 3],
        wraps: bool,
        slot: &[u32],
        positions: Vec<DVec3>,
        n_coils: usize,
        (fields, inverse): (Vec<f32>, Vec<f64>),
    ) -> Self {
        let padding = Padding::new(dims, wraps, slot);
        Self {
            dims,
            wraps,
            positions,
            n_coils,
            fields,
            inverse,
            padding,
        }
    }

    /// Number of points with data.
    pub fn n_points(&self) -> usize {
        self.positions.len()
    }

    /// The residual `Σ (M n − U)²` (V²) of the best axis at every point, by slot; `NaN` where the
    /// axis is undetermined (`MᵀU` in the null space).
    pub fn scan(&self, measured: &[f64], costs: &mut Vec<f64>) {
        costs.clear();
        costs.resize(self.inverse.len() / INVERSE_ENTRIES, f64::NAN);
        super::search_scan::scan(&self.fields, &self.inverse, self.n_coils, measured, costs);
        costs.truncate(self.positions.len());
    }

    /// The slots whose cost is below that of all 26 neighbours (ties broken by lattice index),
    /// with their costs, in lattice index order. A point whose cost is NaN (undetermined axis) or
    /// +∞ is never a minimum.
    ///
    /// The costs are first laid out by lattice index in an array padded by one cell on every
    /// side (`Padding`), so that every point tests its 26 neighbours at fixed offsets, without
    /// bounds checks: a neighbour without a point or an axis holds +∞ (never lower), so does a
    /// cell outside the lattice, and along a wrapping azimuth the padding holds the opposite
    /// end's cost. Only the points that no neighbour undercuts are tested one neighbour at a time
    /// (see the sweep below).
    ///
    /// The arrays live in a per-thread scratch (three per lattice and pose were allocated and
    /// filled anew), and on CPUs with AVX2 the passes are compiled for it (chosen at run time):
    /// the same operations, so the same minima.
    pub fn local_minima(&self, costs: &[f64], out: &mut Vec<(u32, f64)>) {
        thread_local! {
            static SCRATCH: std::cell::RefCell<Sweep> = std::cell::RefCell::default();
        }
        SCRATCH.with_borrow_mut(|sc| {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { self.local_minima_avx2(costs, out, sc) };
                return;
            }
            self.local_minima_with(costs, out, sc);
        });
    }

    /// [`Self::local_minima_with`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn local_minima_avx2(&self, costs: &[f64], out: &mut Vec<(u32, f64)>, sc: &mut Sweep) {
        self.local_minima_with(costs, out, sc);
    }

    /// [`Self::local_minima`] with the scratch arrays `sc`.
    #[inline(always)]
    fn local_minima_with(&self, costs: &[f64], out: &mut Vec<(u32, f64)>, sc: &mut Sweep) {
        let padded = &mut sc.padded;
        padded.clear();
        padded.resize(self.padding.len, f64::INFINITY);
        for (&k, &cost) in self.padding.cell.iter().zip(costs) {
            padded[k as usize] = if cost.is_nan() { f64::INFINITY } else { cost };
        }
        self.sweep(padded, &mut sc.along_a, &mut sc.along_b, out);
    }

    /// The minima of a padded array whose points' cells hold their costs (NaN as +∞): the wrap
    /// cells are filled from their points, then the lowest cost of every point's 3 × 3 × 3 block
    /// is found by three separable passes (a minimum of three along each index, over the whole
    /// array: no branch, and the compiler vectorises them), and only a point whose cost is that
    /// lowest one — no neighbour strictly lower — is compared with its 26 neighbours one by one
    /// for ties, which the lattice indices break (computed from the cells only then). The block's
    /// cells are exactly the neighbours' cells the test reads, so the minima are those of the
    /// test alone (`padded_local_minima_equal_the_definition`). The test alone, with its early
    /// exit on the first lower neighbour, was bound by mispredicted branches: 16 % of `solve`
    /// without `--init` (preset b, −100 dBW, one thread, `perf record`).
    #[inline(always)]
    fn sweep(
        &self,
        padded: &mut [f64],
        along_a: &mut Vec<f64>,
        along_b: &mut Vec<f64>,
        out: &mut Vec<(u32, f64)>,
    ) {
        for &(from, to) in &self.padding.wrap {
            padded[to as usize] = padded[from as usize];
        }
        let len = padded.len();
        let [n0, n1, _] = self.dims;
        let (s1, s2) = (n0 + 2, (n0 + 2) * (n1 + 2));
        // A point's cell has a neighbour on every side, so the passes need only the cells that
        // are not at an end of the array; the ends of `along_a` and `along_b` are never read.
        let min3 = |a: f64, b: f64, c: f64| {
            let m = if b < a { b } else { a };
            if c < m { c } else { m }
        };
        // Each pass writes its array once (its ends +∞), without a first pass that fills it.
        along_a.clear();
        along_a.push(f64::INFINITY);
        along_a.extend(
            padded[..len - 2]
                .iter()
                .zip(&padded[1..len - 1])
                .zip(&padded[2..])
                .map(|((&l, &c), &r)| min3(l, c, r)),
        );
        along_a.push(f64::INFINITY);
        along_b.clear();
        along_b.resize(s1.min(len), f64::INFINITY);
        if len > 2 * s1 {
            along_b.extend(
                along_a[..len - 2 * s1]
                    .iter()
                    .zip(&along_a[s1..len - s1])
                    .zip(&along_a[2 * s1..])
                    .map(|((&l, &c), &r)| min3(l, c, r)),
            );
        }
        along_b.resize(len, f64::INFINITY);
        for (s, &kp) in self.padding.cell.iter().enumerate() {
            let kp = kp as usize;
            let ck = padded[kp];
            let block = min3(along_b[kp - s2], along_b[kp], along_b[kp + s2]);
            if ck == f64::INFINITY || ck > block {
                continue;
            }
            let lower = |&o: &isize| {
                let j = kp.wrapping_add_signed(o);
                let cj = padded[j];
                cj < ck || (cj == ck && self.index_of_cell(j) < self.index_of_cell(kp))
            };
            if !self.padding.offsets.iter().any(lower) {
                out.push((s as u32, ck));
            }
        }
    }

    /// The lattice index of a cell of the padded array that holds a point's cost (the point's
    /// own cell or, along a wrapping azimuth, a padding cell beyond an end).
    fn index_of_cell(&self, cell: usize) -> usize {
        let [n0, n1, _] = self.dims;
        let (p0, p1) = (n0 + 2, n1 + 2);
        let a = (cell % p0) as isize - 1;
        let b = (cell / p0) % p1 - 1;
        let c = cell / (p0 * p1) - 1;
        let a = if self.wraps {
            a.rem_euclid(n0 as isize)
        } else {
            a
        } as usize;
        (c * n1 + b) * n0 + a
    }

    /// The seed pose at `slot`: its position and the best axis for `measured` as angles.
    pub fn seed(&self, slot: u32, measured: &[f64]) -> Option<Pose> {
        let s = slot as usize;
        let n = self.n_coils;
        let (block, l) = (s / LANES, s % LANES);
        let f = &self.fields[block * 3 * n * LANES..][..3 * n * LANES];
        let at = |e: usize| f64::from(f[e * LANES + l]);
        let mut mtu = DVec3::ZERO;
        for (k, m) in measured.iter().enumerate().take(n) {
            mtu += DVec3::new(at(3 * k), at(3 * k + 1), at(3 * k + 2)) * *m;
        }
        let inv = &self.inverse[block * INVERSE_ENTRIES * LANES..][..INVERSE_ENTRIES * LANES];
        let y = apply_inverse(std::array::from_fn(|e| inv[e * LANES + l]), mtu.to_array());
        let n = DVec3::from_array(y).try_normalize()?;
        let (phi, theta) = angles_from_axis(n)?;
        Some(Pose::new(self.positions[s], phi, theta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The minima by the definition, neighbour by neighbour with bounds checks and the wrap.
    fn minima_by_definition(l: &PreparedLattice, slot: &[u32], costs: &[f64]) -> Vec<(u32, f64)> {
        let [n0, n1, n2] = l.dims.map(|n| n as i64);
        let cost_at = |k: i64| match slot[k as usize] {
            NO_POINT => f64::NAN,
            s => costs[s as usize],
        };
        let mut out = Vec::new();
        for k in 0..n0 * n1 * n2 {
            let (a, b, c) = (k % n0, (k / n0) % n1, k / (n0 * n1));
            let ck = cost_at(k);
            if ck.is_nan() || ck == f64::INFINITY {
                continue;
            }
            let mut is_min = true;
            for (da, db, dc) in (0..27).map(|i| (i % 3 - 1, (i / 3) % 3 - 1, i / 9 - 1)) {
                let ja = if l.wraps {
                    (a + da).rem_euclid(n0)
                } else {
                    a + da
                };
                let (jb, jc) = (b + db, c + dc);
                let inside =
                    (0..n0).contains(&ja) && (0..n1).contains(&jb) && (0..n2).contains(&jc);
                if (da, db, dc) == (0, 0, 0) || !inside {
                    continue;
                }
                let j = (jc * n1 + jb) * n0 + ja;
                let cj = cost_at(j);
                let cj = if cj.is_nan() { f64::INFINITY } else { cj };
                if cj < ck || (cj == ck && j < k) {
                    is_min = false;
                }
            }
            if is_min {
                out.push((slot[k as usize], ck));
            }
        }
        out
    }

    /// The padded lattice's minima equal the definition's on random lattices: flat and wrapping,
    /// down to one point along an index, with missing points, undetermined axes (NaN), infinite
    /// costs and many exact ties (costs drawn from a few values).
    #[test]
    fn padded_local_minima_equal_the_definition() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut found = 0;
        for case in 0..400 {
            let dims = [
                rng.random_range(1..7),
                rng.random_range(1..6),
                rng.random_range(1..5),
            ];
            let n: usize = dims.iter().product();
            let mut slot = Vec::with_capacity(n);
            let mut costs = Vec::new();
            for _ in 0..n {
                if rng.random_bool(0.15) {
                    slot.push(NO_POINT);
                    continue;
                }
                slot.push(costs.len() as u32);
                costs.push(match rng.random_range(0..12) {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    v => f64::from(v % (2 + case % 5)),
                });
            }
            let positions = vec![DVec3::ZERO; costs.len()];
            let lattice = PreparedLattice::with_points(
                dims,
                case % 2 == 1,
                &slot,
                positions,
                0,
                Default::default(),
            );
            let mut got = Vec::new();
            lattice.local_minima(&costs, &mut got);
            let want = minima_by_definition(&lattice, &slot, &costs);
            assert_eq!(
                got.iter().map(|m| m.0).collect::<Vec<_>>(),
                want.iter().map(|m| m.0).collect::<Vec<_>>(),
                "case {case}: dims {dims:?}, wraps {}",
                lattice.wraps
            );
            found += got.len();
        }
        assert!(found > 400, "too few minima to test the ties: {found}");
    }
}

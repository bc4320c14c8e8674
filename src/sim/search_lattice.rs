//! One lattice of the global search ([`super::global_search`]) with everything that depends only on
//! the layout precomputed: at every point in the box, the channels' scaled fields `M(x)` and
//! `(MᵀM)⁻¹`. Scanning it for a measurement `U` is then, per point, `n = (MᵀM)⁻¹ MᵀU` normalised and
//! the residual `Σ (M n − U)²` — about 140 flops, no square root of a distance, no angles (those
//! are computed only for the few local minima that become candidates).
//!
//! The data are stored in blocks of [`LANES`] points, component by component, so that the scan's
//! loops run across points and vectorise (SSE2 on any x86-64; AVX2 where the CPU has it, chosen at
//! run time). Every lane performs the same IEEE operations in the same order as the scalar code of
//! the search before it, without fused multiply-adds, so costs and seeds are equal bit for bit
//! (`tests/reference.rs` compares `solve` against files recorded before the change).

use super::direction::angles_from_axis;
use super::forward_model::ForwardModel;
use super::pose::Pose;
use glam::{DMat3, DVec3};

/// Points per block.
pub const LANES: usize = 4;

/// Marks a lattice index with no point (outside the box, or where `MᵀM` is singular).
const NO_POINT: u32 = u32::MAX;

/// A lattice with its layout-dependent data precomputed.
#[derive(Clone, Debug)]
pub struct PreparedLattice {
    /// Points per index `(a, b, c)`; the index is `(c · n1 + b) · n0 + a`.
    pub dims: [usize; 3],
    /// Whether the fastest index `a` wraps around (azimuth).
    pub wraps: bool,
    /// Per lattice index, its slot in the point data or [`NO_POINT`].
    slot: Vec<u32>,
    /// Per slot, the position (m).
    positions: Vec<DVec3>,
    n_coils: usize,
    /// Per block of [`LANES`] slots: per coil `fx, fy, fz` ([`LANES`] each), then the nine entries
    /// of `(MᵀM)⁻¹` column by column ([`LANES`] each).
    data: Vec<f64>,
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
        let stride = (3 * n + 9) * LANES;
        let mut data = vec![0.0; prepared.len().div_ceil(LANES) * stride];
        for (s, (f, inv)) in prepared.iter().enumerate() {
            let block = &mut data[(s / LANES) * stride..][..stride];
            let l = s % LANES;
            for (k, fk) in f.iter().enumerate() {
                block[(3 * k) * LANES + l] = fk.x;
                block[(3 * k + 1) * LANES + l] = fk.y;
                block[(3 * k + 2) * LANES + l] = fk.z;
            }
            for (e, v) in inv.to_cols_array().iter().enumerate() {
                block[(3 * n + e) * LANES + l] = *v;
            }
        }
        Self {
            dims,
            wraps,
            slot,
            positions,
            n_coils: n,
            data,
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
        costs.resize(
            self.data.len() / ((3 * self.n_coils + 9) * LANES) * LANES,
            f64::NAN,
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { scan_avx2(&self.data, self.n_coils, measured, costs) };
            costs.truncate(self.positions.len());
            return;
        }
        scan_blocks(&self.data, self.n_coils, measured, costs);
        costs.truncate(self.positions.len());
    }

    /// The slots whose cost is below that of all 26 neighbours (ties broken by index), with their
    /// costs, in lattice index order.
    ///
    /// The costs are first laid out by lattice index in an array padded by one cell on every
    /// side, so that every point tests its 26 neighbours at fixed offsets, without bounds checks:
    /// a neighbour without a point or an axis holds +∞ (never lower), a cell outside the lattice
    /// holds +∞ and no index (never lower, as a missing neighbour was never compared), and along a
    /// wrapping azimuth the padding holds the opposite end's cost and index. The two neighbours
    /// along the fastest index are tested first, where most points already have a lower one; the
    /// order of the tests does not change which points are minima.
    pub fn local_minima(&self, costs: &[f64], out: &mut Vec<(u32, f64)>) {
        let [n0, n1, n2] = self.dims;
        let (p0, p1, p2) = (n0 + 2, n1 + 2, n2 + 2);
        let mut padded = vec![(f64::INFINITY, u32::MAX); p0 * p1 * p2];
        let padded_index = |a: usize, b: usize, c: usize| ((c + 1) * p1 + b + 1) * p0 + a + 1;
        for c in 0..n2 {
            for b in 0..n1 {
                for a in 0..n0 {
                    let k = (c * n1 + b) * n0 + a;
                    let cost = match self.slot[k] {
                        NO_POINT => f64::INFINITY,
                        s => costs[s as usize],
                    };
                    let cell = (if cost.is_nan() { f64::INFINITY } else { cost }, k as u32);
                    padded[padded_index(a, b, c)] = cell;
                    if self.wraps && a == 0 {
                        padded[padded_index(n0, b, c)] = cell;
                    }
                    if self.wraps && a + 1 == n0 {
                        padded[padded_index(a, b, c) - a - 1] = cell;
                    }
                }
            }
        }
        let (s1, s2) = (p0 as isize, (p0 * p1) as isize);
        let mut offsets: Vec<isize> = vec![-1, 1];
        for dc in -1isize..=1 {
            for db in -1isize..=1 {
                if (db, dc) != (0, 0) {
                    offsets.extend((-1isize..=1).map(|da| da + db * s1 + dc * s2));
                }
            }
        }
        for c in 0..n2 {
            for b in 0..n1 {
                for a in 0..n0 {
                    let k = (c * n1 + b) * n0 + a;
                    let slot = self.slot[k];
                    if slot == NO_POINT || costs[slot as usize].is_nan() {
                        continue;
                    }
                    let kp = padded_index(a, b, c);
                    let ck = padded[kp].0;
                    let lower = |&o: &isize| {
                        let (cj, j) = padded[kp.wrapping_add_signed(o)];
                        cj < ck || (cj == ck && j < k as u32)
                    };
                    if !offsets.iter().any(lower) {
                        out.push((slot, ck));
                    }
                }
            }
        }
    }

    /// The seed pose at `slot`: its position and the best axis for `measured` as angles.
    pub fn seed(&self, slot: u32, measured: &[f64]) -> Option<Pose> {
        let s = slot as usize;
        let stride = (3 * self.n_coils + 9) * LANES;
        let block = &self.data[(s / LANES) * stride..][..stride];
        let l = s % LANES;
        let at = |e: usize| block[e * LANES + l];
        let mut mtu = DVec3::ZERO;
        for (k, m) in measured.iter().enumerate().take(self.n_coils) {
            mtu += DVec3::new(at(3 * k), at(3 * k + 1), at(3 * k + 2)) * *m;
        }
        let base = 3 * self.n_coils;
        let inv = DMat3::from_cols_array(&std::array::from_fn(|e| at(base + e)));
        let n = (inv * mtu).try_normalize()?;
        let (phi, theta) = angles_from_axis(n)?;
        Some(Pose::new(self.positions[s], phi, theta))
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_avx2(data: &[f64], n_coils: usize, measured: &[f64], costs: &mut [f64]) {
    scan_blocks(data, n_coils, measured, costs);
}

/// Entry `e` of a block: its [`LANES`] values.
#[inline(always)]
fn lanes_of(block: &[f64], e: usize) -> &[f64; LANES] {
    block[e * LANES..(e + 1) * LANES]
        .try_into()
        .expect("a block holds whole lanes")
}

/// The scan of [`PreparedLattice::scan`] over all blocks; written lane-wise so that it vectorises.
#[inline(always)]
fn scan_blocks(data: &[f64], n: usize, measured: &[f64], costs: &mut [f64]) {
    let stride = (3 * n + 9) * LANES;
    for (block, out) in data.chunks_exact(stride).zip(costs.chunks_exact_mut(LANES)) {
        let lanes = |e: usize| lanes_of(block, e);
        let mut mx = [0.0f64; LANES];
        let mut my = [0.0f64; LANES];
        let mut mz = [0.0f64; LANES];
        for (k, &m) in measured.iter().enumerate().take(n) {
            let (fx, fy, fz) = (lanes(3 * k), lanes(3 * k + 1), lanes(3 * k + 2));
            for l in 0..LANES {
                mx[l] += fx[l] * m;
                my[l] += fy[l] * m;
                mz[l] += fz[l] * m;
            }
        }
        let inv: [&[f64; LANES]; 9] = std::array::from_fn(|e| lanes(3 * n + e));
        let mut nx = [0.0f64; LANES];
        let mut ny = [0.0f64; LANES];
        let mut nz = [0.0f64; LANES];
        let mut valid = [false; LANES];
        for l in 0..LANES {
            // glam's `DMat3 * DVec3` (columns times components, summed in order), then
            // `try_normalize` (`v · (1 / |v|)`).
            let yx = inv[0][l] * mx[l] + inv[3][l] * my[l] + inv[6][l] * mz[l];
            let yy = inv[1][l] * mx[l] + inv[4][l] * my[l] + inv[7][l] * mz[l];
            let yz = inv[2][l] * mx[l] + inv[5][l] * my[l] + inv[8][l] * mz[l];
            let rcp = 1.0 / (yx * yx + yy * yy + yz * yz).sqrt();
            valid[l] = rcp.is_finite() && rcp > 0.0;
            nx[l] = yx * rcp;
            ny[l] = yy * rcp;
            nz[l] = yz * rcp;
        }
        let mut cost = [0.0f64; LANES];
        for (k, &m) in measured.iter().enumerate().take(n) {
            let (fx, fy, fz) = (lanes(3 * k), lanes(3 * k + 1), lanes(3 * k + 2));
            for l in 0..LANES {
                let r = fx[l] * nx[l] + fy[l] * ny[l] + fz[l] * nz[l] - m;
                cost[l] += r * r;
            }
        }
        for l in 0..LANES {
            out[l] = if valid[l] { cost[l] } else { f64::NAN };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The minima by the definition, neighbour by neighbour with bounds checks and the wrap.
    fn minima_by_definition(l: &PreparedLattice, costs: &[f64]) -> Vec<(u32, f64)> {
        let [n0, n1, n2] = l.dims.map(|n| n as i64);
        let cost_at = |k: i64| match l.slot[k as usize] {
            NO_POINT => f64::NAN,
            s => costs[s as usize],
        };
        let mut out = Vec::new();
        for k in 0..n0 * n1 * n2 {
            let (a, b, c) = (k % n0, (k / n0) % n1, k / (n0 * n1));
            let ck = cost_at(k);
            if ck.is_nan() {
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
                out.push((l.slot[k as usize], ck));
            }
        }
        out
    }

    /// The padded lattice's minima equal the definition's on random lattices: flat and wrapping,
    /// down to one point along an index, with missing points, undetermined axes (NaN) and many
    /// exact ties (costs drawn from a few values).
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
                costs.push(match rng.random_range(0..10) {
                    0 => f64::NAN,
                    v => f64::from(v % (2 + case % 5)),
                });
            }
            let lattice = PreparedLattice {
                dims,
                wraps: case % 2 == 1,
                positions: vec![DVec3::ZERO; costs.len()],
                slot,
                n_coils: 0,
                data: Vec::new(),
            };
            let mut got = Vec::new();
            lattice.local_minima(&costs, &mut got);
            let want = minima_by_definition(&lattice, &costs);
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

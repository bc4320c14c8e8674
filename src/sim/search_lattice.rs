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
    pub fn local_minima(&self, costs: &[f64], out: &mut Vec<(u32, f64)>) {
        let [n0, n1, n2] = self.dims;
        let cost = |k: usize| match self.slot[k] {
            NO_POINT => f64::NAN,
            s => costs[s as usize],
        };
        let neighbour_cost = |k: usize| {
            let c = cost(k);
            if c.is_nan() { f64::INFINITY } else { c }
        };
        for c in 0..n2 {
            for b in 0..n1 {
                for a in 0..n0 {
                    let k = (c * n1 + b) * n0 + a;
                    let ck = cost(k);
                    if ck.is_nan() {
                        continue;
                    }
                    let mut is_min = true;
                    'n: for dc in -1i64..=1 {
                        for db in -1i64..=1 {
                            for da in -1i64..=1 {
                                if (da, db, dc) == (0, 0, 0) {
                                    continue;
                                }
                                let (mut ja, jb, jc) =
                                    (a as i64 + da, b as i64 + db, c as i64 + dc);
                                if self.wraps {
                                    ja = ja.rem_euclid(n0 as i64);
                                }
                                if ja < 0
                                    || jb < 0
                                    || jc < 0
                                    || ja >= n0 as i64
                                    || jb >= n1 as i64
                                    || jc >= n2 as i64
                                {
                                    continue;
                                }
                                let j = (jc as usize * n1 + jb as usize) * n0 + ja as usize;
                                let cj = neighbour_cost(j);
                                if cj < ck || (cj == ck && j < k) {
                                    is_min = false;
                                    break 'n;
                                }
                            }
                        }
                    }
                    if is_min {
                        out.push((self.slot[k], ck));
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

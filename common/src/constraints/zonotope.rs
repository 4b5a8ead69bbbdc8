//! Torque rows of a redundant actuation (`n = 3 < m`, the paper's dual arm): the set
//! `{B tau : tau in the box}` is a zonotope, and each pair of generator columns `(b_i, b_j)`
//! gives a facet normal `nu = b_i x b_j / |b_i x b_j|`; `w = c u + d x + e` lies in it exactly
//! when `|nu . (w - centre)| <= sum_k half_k |nu . b_k|` for every facet: two rows each, with no
//! LP at run time.

use super::error::ConstraintError;
use super::rows::Rows;
use crate::model::{MAX_DOF, PathCoeffs};
use nalgebra::Vector3;

/// Most facet pairs of a zonotope: `C(8, 2)` (its rows, twice that, fit in a [`Rows`]).
const MAX_FACETS: usize = MAX_DOF * (MAX_DOF - 1) / 2;

/// The torque zonotope of a redundant actuation with three generalized coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Zonotope;

impl Zonotope {
    /// The rows at `s` (coefficients `c` of equation (7) there) into `rows`.
    pub fn rows(
        &self,
        c: &PathCoeffs,
        (tau_min, tau_max): (&[f64; MAX_DOF], &[f64; MAX_DOF]),
        s: f64,
        rows: &mut Rows,
    ) -> Result<(), ConstraintError> {
        let m = c.m;
        let col = |j: usize| Vector3::new(c.b[0][j], c.b[1][j], c.b[2][j]);
        let head = |v: &[f64; MAX_DOF]| Vector3::new(v[0], v[1], v[2]);
        let (cc, cd, ce) = (head(&c.c), head(&c.d), head(&c.e));
        let mut centre = Vector3::zeros();
        let mut half = [0.0; MAX_DOF];
        let mut scale: f64 = 0.0;
        for j in 0..m {
            let mid = 0.5 * (tau_min[j] + tau_max[j]);
            half[j] = 0.5 * (tau_max[j] - tau_min[j]);
            let bj = col(j);
            centre += bj * mid;
            scale = scale.max(bj.norm());
        }
        let cols: [Vector3<f64>; MAX_DOF] =
            std::array::from_fn(|j| if j < m { col(j) } else { Vector3::zeros() });
        let (normals, facets) = facet_normals(&cols, m, scale);
        // The normals first, then their rows written in place: the square roots and divisions
        // of one pair do not wait on the rows of the last.
        let base = rows.count;
        for (f, nu) in normals[..facets].iter().enumerate() {
            let mut spread = 0.0;
            for k in 0..m {
                spread += half[k] * nu.dot(&cols[k]).abs();
            }
            let (nc, nd, ne, nw) = (nu.dot(&cc), nu.dot(&cd), nu.dot(&ce), nu.dot(&centre));
            let r = base + 2 * f;
            (rows.a[r], rows.b[r], rows.g[r]) = (nc, nd, nw + spread - ne);
            (rows.a[r + 1], rows.b[r + 1], rows.g[r + 1]) = (-nc, -nd, -nw + spread + ne);
        }
        rows.count = base + 2 * facets;
        if facets == 0 {
            return Err(ConstraintError::DegenerateZonotope { s });
        }
        Ok(())
    }
}

/// The unit normals of the facets spanned by pairs of the `m` generator columns (parallel
/// pairs span none), and how many.
fn facet_normals(
    cols: &[Vector3<f64>; MAX_DOF],
    m: usize,
    scale: f64,
) -> ([Vector3<f64>; MAX_FACETS], usize) {
    let mut normals = [Vector3::zeros(); MAX_FACETS];
    let mut facets = 0;
    for i in 0..m {
        for j in (i + 1)..m {
            let nu = cols[i].cross(&cols[j]);
            let len = nu.norm();
            if len <= 1e-12 * scale * scale {
                continue; // parallel generators: no facet
            }
            normals[facets] = nu / len;
            facets += 1;
        }
    }
    (normals, facets)
}

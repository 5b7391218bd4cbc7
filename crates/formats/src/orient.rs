//! Voxel-axis orientations, as nibabel's `orientations` module defines them, for TrackVis.
//!
//! A `.trk` file stores points in "voxmm" space (voxel indices times voxel size, origin at the
//! corner of voxel 0) along the axes its `voxel_order` names (`LPS`, `RAS`, ...), and carries a
//! `vox_to_ras` affine from voxel indices to RAS+ mm. nibabel (`trk.py`,
//! `get_affine_trackvis_to_rasmm`) maps voxmm to RAS+ mm as
//!
//! ```text
//! p_ras = vox_to_ras · M · (p_voxmm / voxel_size − ½)
//! ```
//!
//! where `M` re-orders and flips the voxel axes from the header's `voxel_order` to the order
//! that `vox_to_ras` implies (identity when they agree). This module computes `M` the way
//! nibabel does, so coordinates agree with it:
//!
//! 1. *Axis codes of an affine* (`io_orientation`): normalise the columns of the 3×3 part,
//!    take its orthogonal polar factor `R` (nibabel uses an SVD; here Newton's iteration
//!    `X ← (X + X⁻ᵀ)/2`, which converges to the same factor for a non-singular matrix), then,
//!    taking input axes from the strongest column entry down, assign each to the output axis of
//!    its largest |entry| and remove that output axis.
//! 2. *Transform between orientations* (`ornt_transform`): for each header axis, the affine
//!    axis with the same world axis, and whether the direction flips.
//! 3. *Its inverse affine* (`inv_ornt_aff`): permute, then flip a flipped axis `i` about the
//!    centre of the volume, `x ↦ (dim_i − 1) − x`.

/// One voxel axis: the world axis it runs along (0 = L-R, 1 = P-A, 2 = I-S) and its sign
/// (+1 towards R/A/S).
pub(crate) type Axis = (usize, f64);

/// Orientation of each voxel axis.
pub(crate) type Ornt = [Axis; 3];

/// Parses axis codes such as `LPS` or `RAS` (upper or lower case).
pub(crate) fn from_codes(codes: &[u8]) -> Option<Ornt> {
    if codes.len() != 3 {
        return None;
    }
    let mut o = [(0, 0.0); 3];
    for (slot, &c) in o.iter_mut().zip(codes) {
        *slot = match c.to_ascii_uppercase() {
            b'L' => (0, -1.0),
            b'R' => (0, 1.0),
            b'P' => (1, -1.0),
            b'A' => (1, 1.0),
            b'I' => (2, -1.0),
            b'S' => (2, 1.0),
            _ => return None,
        };
    }
    let distinct = o[0].0 != o[1].0 && o[0].0 != o[2].0 && o[1].0 != o[2].0;
    distinct.then_some(o)
}

/// nibabel's `io_orientation` for a 4×4 affine (row-major); `None` when the 3×3 part is
/// singular and no axis direction can be told.
pub(crate) fn of_affine(a: &[[f64; 4]; 4]) -> Option<Ornt> {
    let mut rs = [[0.0f64; 3]; 3];
    for c in 0..3 {
        let mut zoom = (0..3).map(|r| a[r][c] * a[r][c]).sum::<f64>().sqrt();
        if zoom == 0.0 {
            zoom = 1.0;
        }
        for r in 0..3 {
            rs[r][c] = a[r][c] / zoom;
        }
    }
    let mut r = polar(rs)?;
    // Strongest column first, stable on ties (np.argsort(np.min(-(R**2), axis=0), 'stable')).
    let key =
        |r: &[[f64; 3]; 3], c: usize| (0..3).map(|i| -(r[i][c] * r[i][c])).fold(0.0, f64::min);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&x, &y| key(&r, x).total_cmp(&key(&r, y)));
    let mut out = [(usize::MAX, 0.0); 3];
    for c in order {
        if (0..3).all(|i| r[i][c].abs() <= 1e-8) {
            return None;
        }
        let mut best = 0;
        for i in 1..3 {
            if r[i][c].abs() > r[best][c].abs() {
                best = i;
            }
        }
        out[c] = (best, r[best][c].signum());
        r[best] = [0.0; 3];
    }
    Some(out)
}

/// Orthogonal polar factor of a non-singular 3×3 matrix.
fn polar(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut x = m;
    for _ in 0..100 {
        let inv_t = inverse_transpose(&x)?;
        let mut next = [[0.0; 3]; 3];
        let mut change = 0.0f64;
        for i in 0..3 {
            for j in 0..3 {
                next[i][j] = 0.5 * (x[i][j] + inv_t[i][j]);
                change = change.max((next[i][j] - x[i][j]).abs());
            }
        }
        x = next;
        if change < 1e-15 {
            break;
        }
    }
    Some(x)
}

fn inverse_transpose(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    // Cofactor matrix divided by the determinant is the inverse transposed.
    let c =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let cof = [
        [c(1, 2, 1, 2), -c(1, 2, 0, 2), c(1, 2, 0, 1)],
        [-c(0, 2, 1, 2), c(0, 2, 0, 2), -c(0, 2, 0, 1)],
        [c(0, 1, 1, 2), -c(0, 1, 0, 2), c(0, 1, 0, 1)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2];
    if !det.is_finite() || det.abs() < 1e-12 {
        return None;
    }
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = cof[i][j] / det;
        }
    }
    Some(out)
}

/// `inv_ornt_aff(ornt_transform(start, end), dims)`: the 4×4 affine taking voxel indices in
/// orientation `start` to voxel indices in orientation `end`, for a volume of `dims` voxels.
pub(crate) fn reorient(start: &Ornt, end: &Ornt, dims: [f64; 3]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    m[3][3] = 1.0;
    for (i, s) in start.iter().enumerate() {
        // Both orientations cover the three world axes once, so a match always exists.
        let (j, e) = end
            .iter()
            .enumerate()
            .find(|(_, e)| e.0 == s.0)
            .map_or((i, s), |(j, e)| (j, e));
        let flip = if s.1 == e.1 { 1.0 } else { -1.0 };
        // Row i of undo_flip · undo_reorder: flip_i · x_j + (flip_i·c_i − c_i), c_i = −(d_i − 1)/2.
        let c = -(dims[i] - 1.0) / 2.0;
        m[i][j] = flip;
        m[i][3] = flip * c - c;
    }
    m
}

/// The axis codes of an orientation (`RAS`, `LPS`, ...), the inverse of [`from_codes`].
pub(crate) fn codes(o: &Ornt) -> String {
    o.iter()
        .map(|&(axis, sign)| match (axis, sign > 0.0) {
            (0, true) => 'R',
            (0, false) => 'L',
            (1, true) => 'A',
            (1, false) => 'P',
            (_, true) => 'S',
            (_, false) => 'I',
        })
        .collect()
}

/// The inverse of an affine 4×4 (last row `0 0 0 1`): `[A⁻¹ | −A⁻¹·t]`; `None` when `A` is
/// singular.
pub(crate) fn invert_affine(a: &[[f64; 4]; 4]) -> Option<[[f64; 4]; 4]> {
    let m = [0, 1, 2].map(|r| [a[r][0], a[r][1], a[r][2]]);
    let it = inverse_transpose(&m)?;
    let mut out = [[0.0; 4]; 4];
    for r in 0..3 {
        for c in 0..3 {
            out[r][c] = it[c][r];
        }
        out[r][3] = -(0..3).map(|k| it[k][r] * a[k][3]).sum::<f64>();
    }
    out[3][3] = 1.0;
    Some(out)
}

/// Row-major 4×4 product.
pub(crate) fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut out = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            out[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const EYE: [[f64; 4]; 4] = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];

    #[test]
    fn codes() {
        assert_eq!(from_codes(b"RAS"), Some([(0, 1.0), (1, 1.0), (2, 1.0)]));
        assert_eq!(from_codes(b"lps"), Some([(0, -1.0), (1, -1.0), (2, 1.0)]));
        assert_eq!(from_codes(b"RRS"), None);
        assert_eq!(from_codes(b"RA"), None);
        assert_eq!(of_affine(&EYE), from_codes(b"RAS"));
        let mut a = EYE;
        a[0] = [0.0, 0.0, -2.0, 5.0];
        a[2] = [3.0, 0.0, 0.0, 1.0];
        // Voxel axis 0 runs along world S, axis 2 along world L.
        assert_eq!(of_affine(&a), from_codes(b"SAL"));
        assert_eq!(of_affine(&[[0.0; 4]; 4]), None);
    }

    #[test]
    fn affine_inverse_and_codes() {
        let a = [
            [0.0, 0.0, -2.0, 5.0],
            [0.0, 1.5, 0.0, -3.0],
            [3.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let p = mul(&invert_affine(&a).unwrap(), &a);
        for (i, row) in p.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "{p:?}");
            }
        }
        assert_eq!(super::codes(&of_affine(&a).unwrap()), "SAL");
        assert_eq!(super::codes(&from_codes(b"lpi").unwrap()), "LPI");
        assert!(invert_affine(&[[0.0; 4]; 4]).is_none());
    }

    #[test]
    fn lps_to_ras_flips_about_the_centre() {
        let lps = from_codes(b"LPS").unwrap();
        let ras = from_codes(b"RAS").unwrap();
        let m = reorient(&lps, &ras, [4.0, 5.0, 7.0]);
        assert_eq!(m[0], [-1.0, 0.0, 0.0, 3.0]);
        assert_eq!(m[1], [0.0, -1.0, 0.0, 4.0]);
        assert_eq!(m[2], [0.0, 0.0, 1.0, 0.0]);
        assert_eq!(reorient(&ras, &ras, [4.0, 5.0, 7.0]), EYE);
    }
}

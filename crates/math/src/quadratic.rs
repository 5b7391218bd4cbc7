/// Real roots `t0 <= t1` of `a t^2 + 2 b t + c = 0` (note the halved linear coefficient,
/// which every ray–quadric equation in gtubes has naturally).
///
/// Uses the cancellation-free form `q = -(b + sign(b) sqrt(b^2 - a c))`, `t = q / a`, `t = c / q`
/// (Numerical Recipes §5.6; pbrt-v4 `Quadratic`), so a root near zero keeps its relative precision
/// even when the other root is large. Callers recentre the ray near the primitive first, so
/// `b^2` and `a c` are of the primitive's size, not of its distance from the origin.
///
/// A vanishing `a` (ray parallel to a cone's generating line) degrades to the linear root; it is
/// returned twice. `None` when there is no real root.
#[inline]
pub fn solve_quadratic(a: f32, b: f32, c: f32) -> Option<(f32, f32)> {
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    if a == 0.0 {
        if b == 0.0 {
            return None;
        }
        let t = -c / (2.0 * b);
        return Some((t, t));
    }
    let q = -(b + disc.sqrt().copysign(b));
    if q == 0.0 {
        // b == 0 and disc == 0: a double root at zero only if c == 0 as well.
        return Some((0.0, 0.0));
    }
    let (r0, r1) = (q / a, c / q);
    Some(if r0 <= r1 { (r0, r1) } else { (r1, r0) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots() {
        // (t - 1)(t - 3) = t^2 - 4 t + 3
        assert_eq!(solve_quadratic(1.0, -2.0, 3.0), Some((1.0, 3.0)));
        assert_eq!(solve_quadratic(1.0, 0.0, 1.0), None);
        // linear: 2 * 2 t + 4 = 0 -> t = -1
        assert_eq!(solve_quadratic(0.0, 2.0, 4.0), Some((-1.0, -1.0)));
    }

    #[test]
    fn small_root_keeps_precision() {
        // roots 1e-4 and 1e4: t^2 - (1e4 + 1e-4) t + 1 = 0
        let (t0, t1) = solve_quadratic(1.0, -0.5 * (1e4 + 1e-4), 1.0).unwrap();
        assert!((t0 - 1e-4).abs() < 1e-9, "{t0}");
        assert!((t1 - 1e4).abs() < 1e-1, "{t1}");
    }
}

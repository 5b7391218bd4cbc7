//! A minimum screen-space width for thin tubes (`--min-pixel-width W`), a visual aid that
//! changes the geometry, as Embree's min-width curves do.
//!
//! A tube far thinner than a pixel is hit by only some of the rays through the pixels it
//! crosses (one per pixel centre): a long axon of radius 0.5 µm over 5 mm renders as scattered
//! dots. Here every radius grows, before the BVH is built, so that no tube projects narrower
//! than W pixels: a pixel at depth `d` along the view direction covers
//! `s(d) = 2 · d · tan(fovy/2) / H` world units (`Camera::pixel_size_at`, H the image height;
//! depth along the view axis, not distance to the eye, because the image plane is flat and
//! pixels are equally tall across it), so the radius becomes `r' = max(r, W/2 · s(d))`. Points
//! behind the eye keep their radius. The result depends on the camera: resolve the camera first
//! (on the unwidened bounds), widen, then build the scene; the viewer widens again when the view
//! comes to rest.

use gtubes_render::Camera;
use gtubes_tubes::{TubeError, TubeSet};

/// Widens `tubes` so that each point's sphere is at least `width` pixels across for `cam`;
/// returns how many radii grew. `width <= 0` changes nothing. Fails only where a widened
/// radius is not finite (a camera billions of units away).
pub fn min_pixel_width(tubes: &mut TubeSet, cam: &Camera, width: f32) -> Result<usize, TubeError> {
    if width.is_nan() || width <= 0.0 {
        return Ok(0);
    }
    let f = cam.forward();
    let half = 0.5 * width as f64;
    let mut grown = 0;
    tubes.map_points(|mut p| {
        let c = [p.center.x as f64, p.center.y as f64, p.center.z as f64];
        let depth = (0..3).map(|k| (c[k] - cam.eye[k]) * f[k]).sum::<f64>();
        let want = (half * cam.pixel_size_at(depth)) as f32;
        if depth > 0.0 && want > p.radius {
            p.radius = want;
            grown += 1;
        }
        p
    })?;
    Ok(grown)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radii_grow_to_the_pixel_width_at_their_depth() {
        let cam =
            Camera::look_at([0.0, 0.0, 10.0], [0.0; 3], [0.0, 1.0, 0.0], 90.0, 100, 100).unwrap();
        // Two points at depth 10 and 20: a pixel there is 0.2 and 0.4 units; one behind the eye.
        let pts = vec![
            gtubes_math::Sphere::new(gtubes_math::Vec3::new(0.0, 0.0, 0.0), 0.001),
            gtubes_math::Sphere::new(gtubes_math::Vec3::new(1.0, 0.0, -10.0), 0.001),
            gtubes_math::Sphere::new(gtubes_math::Vec3::new(0.0, 0.0, 11.0), 0.001),
            gtubes_math::Sphere::new(gtubes_math::Vec3::new(0.0, 1.0, 0.0), 5.0),
        ];
        let mut t = TubeSet::new(pts, &[-1, 0, 0, 0]).unwrap();
        assert_eq!(min_pixel_width(&mut t, &cam, 0.0).unwrap(), 0);
        assert_eq!(min_pixel_width(&mut t, &cam, 2.0).unwrap(), 2);
        let r: Vec<f32> = t.points().iter().map(|p| p.radius).collect();
        assert!(
            (r[0] - 0.2).abs() < 1e-6 && (r[1] - 0.4).abs() < 1e-6,
            "{r:?}"
        );
        assert_eq!((r[2], r[3]), (0.001, 5.0));
    }
}

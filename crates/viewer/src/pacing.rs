//! How the viewer stays responsive: which resolution to render next, and the rates it reports.
//!
//! While the camera moves, a frame is rendered at `1/s` of the window's resolution in each
//! direction (`s²` fewer rays) and shown upscaled, nearest neighbour. `s` is picked from the
//! measured ray rate so that one frame fits the motion budget [`MOTION_FRAME_SECONDS`]: the ray
//! rate depends on the scene, the renderer, the view and the machine, so a fixed factor would be
//! too coarse for a small scene and too slow for a big one. Once the camera rests
//! ([`REST_SECONDS`] without input) the view is refined to full resolution (through `s = 2`
//! first when the motion factor was coarser, so a sharper image comes sooner).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Render-time budget of one frame while the camera moves: 1/30 s leaves room for the
/// upscale and the present and keeps the display above 20 fps.
pub const MOTION_FRAME_SECONDS: f64 = 1.0 / 30.0;

/// The camera is at rest when no input moved it for this long.
pub const REST_SECONDS: f64 = 0.15;

/// Reduction factors tried, finest first. 8 is the floor: coarser blocks are unreadable.
pub const FACTORS: [u32; 6] = [1, 2, 3, 4, 6, 8];

/// The finest factor whose frame is expected within `budget` seconds at `rays_per_second`,
/// for a `width × height` window; the coarsest factor when none is (or nothing was measured
/// yet and `rays_per_second` is 0).
pub fn motion_factor(width: u32, height: u32, rays_per_second: f64, budget: f64) -> u32 {
    for &s in &FACTORS {
        let rays = (width.div_ceil(s) as f64) * (height.div_ceil(s) as f64);
        if rays <= rays_per_second * budget {
            return s;
        }
    }
    *FACTORS.last().unwrap()
}

/// The next factor when refining a resting view shown at factor `shown` (1 is full).
pub fn refine_factor(shown: u32) -> u32 {
    if shown > 2 {
        2
    } else {
        1
    }
}

/// Reduced size of a `width × height` image at factor `s` (never empty).
pub fn reduced_size(width: u32, height: u32, s: u32) -> (u32, u32) {
    (width.div_ceil(s).max(1), height.div_ceil(s).max(1))
}

/// Frames shown per second over a sliding one-second window.
#[derive(Debug, Default)]
pub struct FpsCounter {
    shown: VecDeque<Instant>,
}

impl FpsCounter {
    /// Records a frame shown at `now`.
    pub fn tick(&mut self, now: Instant) {
        self.shown.push_back(now);
        while let Some(&t) = self.shown.front() {
            if now.duration_since(t) > Duration::from_secs(1) {
                self.shown.pop_front();
            } else {
                break;
            }
        }
    }

    /// Frames per second: frames in the window over the time they span, 0 with fewer than two.
    pub fn fps(&self, now: Instant) -> f64 {
        let recent: Vec<_> = self
            .shown
            .iter()
            .filter(|&&t| now.duration_since(t) <= Duration::from_secs(1))
            .collect();
        if recent.len() < 2 {
            return 0.0;
        }
        let span = recent[recent.len() - 1]
            .duration_since(*recent[0])
            .as_secs_f64();
        if span <= 0.0 {
            0.0
        } else {
            (recent.len() - 1) as f64 / span
        }
    }
}

/// Smoothed ray rate (exponential moving average of rays per second of render time).
#[derive(Debug, Default, Clone, Copy)]
pub struct RayRate {
    /// Rays per second; 0 until the first frame.
    pub rays_per_second: f64,
}

impl RayRate {
    /// Adds a frame of `rays` traced in `seconds`.
    pub fn add(&mut self, rays: u64, seconds: f64) {
        let rate = rays as f64 / seconds.max(1e-6);
        self.rays_per_second = if self.rays_per_second == 0.0 {
            rate
        } else {
            0.7 * self.rays_per_second + 0.3 * rate
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_follows_the_ray_rate() {
        // 1024x768 = 786K rays; at 30 fps a 1/30 s budget.
        assert_eq!(motion_factor(1024, 768, 0.0, MOTION_FRAME_SECONDS), 8);
        assert_eq!(motion_factor(1024, 768, 100e6, MOTION_FRAME_SECONDS), 1);
        // 12 Mrays/s: 400K rays per budget: 1/2 (197K rays) fits, full (786K) does not.
        assert_eq!(motion_factor(1024, 768, 12e6, MOTION_FRAME_SECONDS), 2);
        assert_eq!(motion_factor(1024, 768, 2e6, MOTION_FRAME_SECONDS), 4);
        assert_eq!(refine_factor(4), 2);
        assert_eq!(refine_factor(2), 1);
        assert_eq!(reduced_size(1025, 3, 2), (513, 2));
    }

    #[test]
    fn fps_over_a_second() {
        let t0 = Instant::now();
        let mut c = FpsCounter::default();
        for i in 0..=20 {
            c.tick(t0 + Duration::from_millis(50 * i));
        }
        let fps = c.fps(t0 + Duration::from_millis(1000));
        assert!((fps - 20.0).abs() < 1e-6, "{fps}");
        assert_eq!(c.fps(t0 + Duration::from_secs(10)), 0.0);
    }

    #[test]
    fn ray_rate_smooths() {
        let mut r = RayRate::default();
        r.add(1_000_000, 0.1);
        assert!((r.rays_per_second - 1e7).abs() < 1.0);
        r.add(1_000_000, 0.05);
        assert!((r.rays_per_second - 1.3e7).abs() < 1.0);
    }
}

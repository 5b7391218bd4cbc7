/// Bytes a scene holds, reported by the crate that allocates them (pbrt's memory counters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryReport {
    /// Spheres (16 B per point) and predecessor indices (4 B per point).
    pub geometry: usize,
    /// BVH nodes.
    pub bvh: usize,
    /// Colours, material ids (only with more than one) and optional index maps: not
    /// geometry, reported apart.
    pub attributes: usize,
    /// Number of links, the denominator of bytes per link.
    pub links: usize,
}

impl MemoryReport {
    /// Geometry plus BVH per link: the figure compared with Embree's ~57 B per segment.
    pub fn bytes_per_link(&self) -> f64 {
        if self.links == 0 {
            return 0.0;
        }
        (self.geometry + self.bvh) as f64 / self.links as f64
    }
}

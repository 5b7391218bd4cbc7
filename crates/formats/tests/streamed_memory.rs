//! The streamed conversion's heap stays bounded whatever the input's size: converting a
//! `.tck`, a `.tubes`, a binary `.vtk` and a peer `.txt` of 3M points peaks within a quarter
//! of what 1M points take (14-18 MB measured: a few pieces, plus the `.gtubes` brick index's
//! small per-chunk state, which does grow with the points), far below the ~36 B per point that
//! loading them with colours holds. An SWC also holds its id index, 4 B per id (19 MB at 1M
//! samples, 30 MB at 3M, where loading holds over 40 B per sample). One `#[test]`, so the counter
//! below sees one conversion at a time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use gtubes_formats::{PointRule, StreamedInput};

/// Tracks the bytes live on the heap and their peak since the last reset.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        grew(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new >= l.size() {
            grew(new - l.size());
        } else {
            LIVE.fetch_sub(l.size() - new, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// A `.tck` of `points` points in streamlines of 100.
fn write_tck(path: &Path, points: usize) {
    let h = "mrtrix tracks\ndatatype: Float32LE\nfile: . 64\nEND\n";
    let mut b = h.as_bytes().to_vec();
    b.resize(64, b' ');
    for i in 0..points {
        let t = (i % 100) as f32;
        for v in [t, (i / 100) as f32 * 0.01, 0.5 * t] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        if i % 100 == 99 {
            b.extend_from_slice(&[0, 0, 0xc0, 0x7f].repeat(3));
        }
    }
    b.extend_from_slice(&f32::INFINITY.to_le_bytes().repeat(3));
    std::fs::write(path, b).unwrap();
}

/// A `.tubes` of `points` points in chains of 100.
fn write_tubes(path: &Path, points: usize) {
    let mut b = b"TUBEPTS1".to_vec();
    b.extend_from_slice(&(points as u64).to_le_bytes());
    for i in 0..points {
        let t = (i % 100) as f32;
        for v in [t, (i / 100) as f32, 0.0, 0.2] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let p = if i % 100 == 0 { -1 } else { i as i32 - 1 };
        b.extend_from_slice(&p.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

/// A binary legacy VTK (5.x cell layout) of `points` points in lines of 100, with a per-point
/// `radius` array after the lines, which the conversion reads alongside the points.
fn write_vtk(path: &Path, points: usize) {
    let lines = points / 100;
    let mut b =
        format!("# vtk DataFile Version 5.1\nm\nBINARY\nDATASET POLYDATA\nPOINTS {points} float\n")
            .into_bytes();
    for i in 0..points {
        let t = (i % 100) as f32;
        for v in [t, (i / 100) as f32, 0.0] {
            b.extend_from_slice(&v.to_be_bytes());
        }
    }
    b.extend_from_slice(
        format!("\nLINES {} {points}\nOFFSETS vtktypeint64\n", lines + 1).as_bytes(),
    );
    for k in 0..=lines {
        b.extend_from_slice(&(100 * k as i64).to_be_bytes());
    }
    b.extend_from_slice(b"\nCONNECTIVITY vtktypeint64\n");
    for i in 0..points {
        b.extend_from_slice(&(i as i64).to_be_bytes());
    }
    b.extend_from_slice(
        format!("\nPOINT_DATA {points}\nSCALARS radius float\nLOOKUP_TABLE default\n").as_bytes(),
    );
    for i in 0..points {
        b.extend_from_slice(&(0.1 + (i % 7) as f32 * 0.01).to_be_bytes());
    }
    std::fs::write(path, b).unwrap();
}

/// An SWC of `points` samples in dendrites of 100 (ids 1..=n, the usual dense ids).
fn write_swc(path: &Path, points: usize) {
    let mut b = b"# id type x y z radius parent\n".to_vec();
    for i in 0..points {
        let p = if i % 100 == 0 { -1 } else { i as i64 };
        let line = format!("{} 3 {} {} 0 0.25 {p}\n", i + 1, i % 100, i / 100);
        b.extend_from_slice(line.as_bytes());
    }
    std::fs::write(path, b).unwrap();
}

/// A peer `.txt` of `points` points in chains of 100.
fn write_txt(path: &Path, points: usize) {
    let mut b = Vec::new();
    for i in 0..points {
        let p = if i % 100 == 0 { -1 } else { i as i64 - 1 };
        b.extend_from_slice(format!("{} {} 0 0.25 {p}\n", i % 100, i / 100).as_bytes());
    }
    std::fs::write(path, b).unwrap();
}

/// The peak heap of converting `input` to `out` (beyond what was live before).
fn peak_of(input: &Path, out: &Path, rule: &PointRule) -> usize {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let s = StreamedInput::open(input).unwrap().expect("streamable");
    let (_, m) = s.convert(out, rule, &|_, _| {}).unwrap();
    drop(m);
    PEAK.load(Ordering::Relaxed) - before
}

#[test]
fn conversion_memory_does_not_grow_with_the_input() {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("streamed-memory");
    std::fs::create_dir_all(&d).unwrap();
    let colored = PointRule {
        color: Some([0.2, 0.4, 0.6]),
        ..PointRule::default()
    };
    let (small, large) = (1_000_000, 3_000_000);
    // Bytes per point the conversion may hold: an SWC's id index, 4 B per id in its range
    // (8 B per sample at most: the range is then sparse and a sorted list of 16 B is used).
    for (ext, write, per_point) in [
        ("tck", write_tck as fn(&Path, usize), 0),
        ("tubes", write_tubes, 0),
        ("vtk", write_vtk, 0),
        ("swc", write_swc, 4),
        ("txt", write_txt, 0),
    ] {
        let mut peaks = Vec::new();
        for n in [small, large] {
            let input = d.join(format!("in{n}.{ext}"));
            write(&input, n);
            let out = d.join("out.gtubes");
            peaks.push(peak_of(&input, &out, &colored));
            std::fs::remove_file(&input).unwrap();
            // The converted file has no name on Unix (`NativeStream::create_unnamed`).
            assert!(
                !out.exists() || cfg!(not(unix)),
                "{ext}: {} left",
                out.display()
            );
            let _ = std::fs::remove_file(&out);
        }
        let (p1, p3) = (peaks[0], peaks[1]);
        eprintln!("{ext}: peak heap {p1} B at {small} points, {p3} B at {large}");
        // Loading the large input would hold its 20 B spheres, 4 B predecessors and 12 B
        // colours per point: 108 MB.
        let held = per_point * (large - small);
        assert!(
            p3 < (32 << 20) + per_point * large,
            "{ext}: {p3} bytes at peak for {large} points"
        );
        assert!(
            p3 < p1 + p1 / 4 + (1 << 20) + held,
            "{ext}: {p1} bytes at peak for {small} points, {p3} for {large}"
        );
    }
}

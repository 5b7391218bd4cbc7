//! Generation speed and peak memory of every large generator, each run in a fresh process so
//! that its peak RSS is its own.
//!
//! ```text
//! cargo run --release -p gtubes-gen --example gen_speed              # 1M and 10M links
//! cargo run --release -p gtubes-gen --example gen_speed -- 50000000  # any sizes
//! ```
//!
//! Prints one row per (kind, size): links, points, seconds, peak RSS and bytes per link.

use std::process::Command;
use std::time::Instant;

use gtubes_gen::{
    assemble, demo_neuron, density_box, dti_bundle, flow_lines, BundleParams, Field, FlowParams,
};

const KINDS: [&str; 7] = [
    "tornado",
    "tornado-pathlines",
    "abc",
    "double-gyre",
    "double-gyre-pathlines",
    "bundle",
    "assemble",
];

/// Generates about `links` links of `kind`; returns (links, points).
fn one(kind: &str, links: usize) -> (usize, usize) {
    let flow = |field: Field, pathlines: bool| {
        let p = FlowParams {
            pathlines,
            ..FlowParams::new(field).with_links(links)
        };
        let g = flow_lines(field, &p).expect("valid parameters");
        (g.links(), g.tubes.len())
    };
    match kind {
        "tornado" => flow(Field::Tornado, false),
        "tornado-pathlines" => flow(Field::Tornado, true),
        "abc" => flow(Field::Abc, false),
        "double-gyre" => flow(Field::DoubleGyre, false),
        "double-gyre-pathlines" => flow(Field::DoubleGyre, true),
        "bundle" => {
            let p = BundleParams {
                lines: links.div_ceil(99),
                points_per_line: 100,
                ..Default::default()
            };
            let g = dti_bundle(&p).expect("valid parameters");
            (g.links(), g.tubes.len())
        }
        "assemble" => {
            let bases: Vec<_> = (1..=4).map(demo_neuron).collect();
            let per: usize = bases.iter().map(|b| b.len() - 1).sum::<usize>() / bases.len();
            let count = links.div_ceil(per);
            let side = density_box(&bases, count, 1.0);
            let set = assemble(&bases, count, side, 1).expect("valid parameters");
            let s = set.stats();
            (s.links, s.points)
        }
        _ => panic!("unknown kind {kind}; one of {KINDS:?}"),
    }
}

fn peak_rss_bytes() -> u64 {
    // SAFETY: getrusage only writes the struct we pass.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    u.ru_maxrss as u64 * 1024 // kilobytes on Linux
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--one") {
        let links: usize = args[2].parse().expect("links");
        let before = peak_rss_bytes();
        let t = Instant::now();
        let (links, points) = one(&args[1], links);
        let secs = t.elapsed().as_secs_f64();
        let peak = peak_rss_bytes();
        println!("{links} {points} {secs} {peak} {before}");
        return;
    }
    let sizes: Vec<usize> = if args.is_empty() {
        vec![1_000_000, 10_000_000]
    } else {
        args.iter()
            .map(|a| a.parse().expect("a link count"))
            .collect()
    };
    let exe = std::env::current_exe().expect("own path");
    println!(
        "threads {}\n| kind | links | points | time (s) | Mlinks/s | peak RSS (MB) | B/link |",
        rayon::current_num_threads()
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for &n in &sizes {
        for kind in KINDS {
            let out = Command::new(&exe)
                .args(["--one", kind, &n.to_string()])
                .output()
                .expect("run child");
            let s = String::from_utf8_lossy(&out.stdout);
            let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let [links, points, secs, peak, _before] = v[..] else {
                panic!("child failed: {}", String::from_utf8_lossy(&out.stderr));
            };
            println!(
                "| {kind} | {links} | {points} | {secs:.3} | {:.1} | {:.0} | {:.1} |",
                links / secs / 1e6,
                peak / 1e6,
                peak / links
            );
        }
    }
}

#[test]
fn every_kind_generates() {
    for kind in KINDS {
        let (links, points) = one(kind, 20_000);
        assert!(links > 1000 && points > links, "{kind}: {links}");
    }
}

//! gtubes against an independent renderer: depth buffers that Embree 3.13.5 (round linear
//! curves: the same exact surface) wrote for the peer scenes in tests/data/peers, with the
//! explicit cameras in tests/data/ref/embree/cameras.txt (made with shared/peers/embree_bench,
//! 128x96, fovy 35, up +y). Grazing pixels may flip between hit and miss in either renderer;
//! everything else must agree to single-precision accuracy.

use crate::util::*;

#[test]
fn depth_matches_embree_on_peer_scenes() {
    let cams = std::fs::read_to_string(data("ref/embree/cameras.txt")).unwrap();
    let d = scratch("peers_depth");
    for line in cams.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (name, eye, target) = (f[0], f[1], f[2]);
        let input = ["txt", "tubes"]
            .iter()
            .map(|e| data(&format!("peers/{name}.{e}")))
            .find(|p| std::path::Path::new(p).exists())
            .unwrap();
        let npy = d.join(format!("{name}.npy"));
        ok(&[
            "render",
            &input,
            "-o",
            d.join(format!("{name}.png")).to_str().unwrap(),
            "--size",
            "128x96",
            "--camera-pos",
            eye,
            "--camera-target",
            target,
            "--camera-up",
            "0,1,0",
            "--fovy",
            "35",
            "--depth",
            npy.to_str().unwrap(),
        ]);
        let (_, ours) = gtubes_formats::read_npy_f32(&npy).unwrap();
        let theirs: Vec<f32> = std::fs::read(data(&format!("ref/embree/{name}.depth.f32")))
            .unwrap()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        assert_eq!(ours.len(), theirs.len());
        let (mut both, mut flips, mut worst) = (0, 0, 0f32);
        for (a, b) in ours.iter().zip(&theirs) {
            match (a.is_finite(), b.is_finite()) {
                (true, true) => {
                    both += 1;
                    worst = worst.max((a - b).abs() / b);
                }
                (false, false) => {}
                _ => flips += 1,
            }
        }
        assert!(both > 200, "{name}: only {both} pixels hit");
        assert!(
            flips * 100 <= both,
            "{name}: {flips} hit/miss disagreements of {both}"
        );
        assert!(worst < 1e-5, "{name}: relative depth difference {worst}");
    }
}

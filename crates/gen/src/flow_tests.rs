use super::*;
use gtubes_tubes::NO_PARENT;

fn small(field: Field) -> FlowParams {
    FlowParams {
        lines: 40,
        steps: 60,
        ..FlowParams::new(field)
    }
}

/// Solid-body rotation about the vertical axis through (0.5, 0.5) with angular speed ω: every
/// streamline is a circle, so RK4 must keep points on it.
struct Rotation {
    omega: f64,
}

impl VelocityField for Rotation {
    fn velocity(&self, p: DVec3, _t: f64) -> DVec3 {
        DVec3::new(-self.omega * (p.y - 0.5), self.omega * (p.x - 0.5), 0.0)
    }
    fn domain(&self) -> (DVec3, DVec3) {
        (DVec3::ZERO, DVec3::ONE)
    }
    fn periodic(&self) -> bool {
        true // never stop: the circles through the box corners leave the box
    }
}

fn same(a: &Generated, b: &Generated) -> bool {
    a.tubes.points() == b.tubes.points()
        && a.tubes.parent() == b.tubes.parent()
        && a.lines == b.lines
        && a.attributes == b.attributes
}

#[test]
fn deterministic_per_seed_and_thread_count() {
    for field in Field::ALL {
        for pathlines in [false, true] {
            let p = FlowParams {
                pathlines,
                ..small(field)
            };
            let a = flow_lines(field, &p).unwrap();
            assert!(same(&a, &flow_lines(field, &p).unwrap()));
            let other = FlowParams {
                seed: 2,
                ..p.clone()
            };
            assert_ne!(
                a.tubes.points(),
                flow_lines(field, &other).unwrap().tubes.points()
            );
            let run = |threads| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| flow_lines(field, &p).unwrap())
            };
            assert!(same(&run(1), &run(2)), "{field:?} pathlines={pathlines}");
            assert!(same(&a, &run(1)));
        }
    }
}

#[test]
fn counts_follow_the_documented_rule() {
    // ABC never stops: exactly lines × steps links.
    let p = small(Field::Abc);
    let g = flow_lines(Field::Abc, &p).unwrap();
    let s = g.tubes.stats();
    assert_eq!(s.points, p.lines * (p.steps + 1));
    assert_eq!(s.links, p.lines * p.steps);
    assert_eq!(s.roots, p.lines);
    assert_eq!(g.links(), s.links);
    // The tornado drifts outwards: some lines stop, each kept line has >= 2 points inside.
    let p = FlowParams {
        lines: 200,
        steps: 400,
        ..FlowParams::new(Field::Tornado)
    };
    let g = flow_lines(Field::Tornado, &p).unwrap();
    let s = g.tubes.stats();
    assert!(
        s.links < p.lines * p.steps,
        "some tornado lines leave the cube"
    );
    assert!(s.links > p.lines * p.steps / 10);
    assert_eq!(s.links, s.points - s.roots);
    assert_eq!(g.lines.len(), s.roots);
    let roots: Vec<u32> = (0..g.tubes.len() as u32)
        .filter(|&i| g.tubes.parent()[i as usize] == NO_PARENT)
        .collect();
    assert_eq!(roots, g.lines);
    let mut ends = g.lines[1..].iter().map(|&x| x as usize).collect::<Vec<_>>();
    ends.push(g.tubes.len());
    for (&start, &end) in g.lines.iter().zip(&ends) {
        assert!(end - start as usize >= 2);
    }
    for q in g.tubes.points() {
        assert!(q.center.cmpge(Vec3::ZERO).all() && q.center.cmple(Vec3::ONE).all());
    }
    for (name, v) in &g.attributes {
        assert_eq!(v.len(), g.tubes.len(), "{name}");
    }
}

use gtubes_math::Vec3;

#[test]
fn with_links_splits_a_budget() {
    let p = FlowParams::new(Field::Abc).with_links(1000);
    assert_eq!(p.lines, 5);
    assert_eq!(flow_lines(Field::Abc, &p).unwrap().links(), 1000);
}

/// Max distance between point `k` of the coarse run and point `k · r` of a run with `dt / r`.
fn abc_error(dt: f64, steps: usize, r: usize) -> f64 {
    let base = FlowParams {
        lines: 8,
        steps,
        dt,
        ..FlowParams::new(Field::Abc)
    };
    let fine = FlowParams {
        steps: steps * r,
        dt: dt / r as f64,
        ..base.clone()
    };
    let a = flow_lines(Field::Abc, &base).unwrap();
    let b = flow_lines(Field::Abc, &fine).unwrap();
    let mut err: f64 = 0.0;
    for l in 0..base.lines {
        for k in 0..=steps {
            let pa = a.tubes.points()[l * (steps + 1) + k].center;
            let pb = b.tubes.points()[l * (steps * r + 1) + k * r].center;
            err = err.max(pa.distance(pb) as f64);
        }
    }
    err
}

#[test]
fn rk4_matches_a_finer_integration_with_fourth_order_convergence() {
    // Over t in [0, 4]: the same seeds (they do not depend on dt) at 1/32 of the step.
    let e1 = abc_error(0.1, 40, 32);
    let e2 = abc_error(0.05, 80, 16);
    assert!(e2 < 2e-4, "dt 0.05: {e2}");
    let order = (e1 / e2).log2();
    assert!(
        (3.3..4.7).contains(&order),
        "errors {e1} {e2}: order {order}"
    );
}

#[test]
fn solid_body_rotation_stays_on_its_circles() {
    let omega = 2.0;
    let p = FlowParams {
        lines: 16,
        steps: 2000,
        dt: 0.025, // h ω = 0.05; 2000 steps = 15.9 turns
        radius: RadiusRule::Constant(0.01),
        ..FlowParams::new(Field::Abc)
    };
    let g = flow_lines_in(&Rotation { omega }, &p).unwrap();
    let c = Vec3::new(0.5, 0.5, 0.0);
    let rho = |v: Vec3| ((v - c) * Vec3::new(1.0, 1.0, 0.0)).length();
    let speed = g.attribute("speed").unwrap();
    for l in 0..p.lines {
        let line = &g.tubes.points()[l * (p.steps + 1)..(l + 1) * (p.steps + 1)];
        let r0 = rho(line[0].center);
        for (k, q) in line.iter().enumerate() {
            assert!((rho(q.center) - r0).abs() < 2e-6, "line {l} point {k}");
            assert_eq!(q.center.z, line[0].center.z);
            let s = speed[l * (p.steps + 1) + k];
            assert!((s - omega as f32 * r0).abs() < 1e-5);
        }
        // After whole turns the phase is right too: 2π/(ω h) steps per turn.
        let per_turn = std::f64::consts::TAU / (omega * p.dt);
        let k = (per_turn * 15.0).round() as usize;
        let ahead = (k as f64 - per_turn * 15.0) * omega * p.dt * r0 as f64;
        let d = line[k].center.distance(line[0].center) as f64;
        assert!((d - ahead.abs()).abs() < 1e-4, "{d} vs {ahead}");
    }
}

#[test]
fn speed_and_time_attributes_match_the_field_at_the_points() {
    let check = |field: Field, pathlines: bool, f: &dyn Fn(DVec3, f64) -> DVec3| {
        let p = FlowParams {
            pathlines,
            t0: 3.0,
            ..small(field)
        };
        let g = flow_lines(field, &p).unwrap();
        let speed = g.attribute("speed").unwrap();
        let time = g.attribute("time").unwrap();
        let mut bad = 0;
        for (i, q) in g.tubes.points().iter().enumerate() {
            let t = if pathlines { time[i] as f64 } else { p.t0 };
            let want = f(q.center.as_dvec3(), t).length();
            if (speed[i] as f64 - want).abs() > 1e-4 * (1.0 + want) {
                bad += 1;
            }
        }
        // The tornado's swirl is discontinuous (Crawfis's own note): allow a rare point that
        // rounding to f32 put on the other side.
        assert!(
            bad <= g.tubes.len() / 1000,
            "{field:?}: {bad} of {}",
            g.tubes.len()
        );
        // Time: k dt from the line start (streamlines) or t0 + k dt (pathlines).
        for (l, &start) in g.lines.iter().enumerate() {
            let start = start as usize;
            let end = g.lines.get(l + 1).map_or(g.tubes.len(), |&e| e as usize);
            for (k, &t) in time[start..end].iter().enumerate() {
                let want = k as f64 * p.dt + if pathlines { p.t0 } else { 0.0 };
                assert!((t as f64 - want).abs() < 1e-5, "{t} vs {want}");
            }
        }
    };
    let abc = Abc::default();
    check(Field::Abc, false, &|x, t| abc.velocity(x, t));
    check(Field::Tornado, false, &|x, t| Tornado.velocity(x, t));
    check(Field::Tornado, true, &|x, t| Tornado.velocity(x, t));
    // Double-gyre pathlines store time in z; the field ignores z.
    let dg = DoubleGyre::default();
    check(Field::DoubleGyre, true, &|x, t| dg.velocity(x, t));
    check(Field::DoubleGyre, false, &|x, t| dg.velocity(x, t));
}

#[test]
fn double_gyre_z_is_a_layer_or_time() {
    for pathlines in [false, true] {
        let p = FlowParams {
            pathlines,
            ..small(Field::DoubleGyre)
        };
        let g = flow_lines(Field::DoubleGyre, &p).unwrap();
        for &start in &g.lines {
            let line = &g.tubes.points()[start as usize..start as usize + 2];
            if pathlines {
                assert_eq!(line[0].center.z, 0.0);
                assert!((line[1].center.z - 1.0 / p.steps as f32).abs() < 1e-6);
            } else {
                assert_eq!(line[0].center.z, line[1].center.z);
            }
        }
        let b = g.tubes.stats();
        assert!(b.points > 0);
        for q in g.tubes.points() {
            assert!((0.0..=1.0).contains(&q.center.z));
            assert!((0.0..=2.0).contains(&q.center.x) && (0.0..=1.0).contains(&q.center.y));
        }
    }
}

#[test]
fn radius_by_speed_spans_min_to_max() {
    for field in Field::ALL {
        let p = FlowParams {
            radius: RadiusRule::BySpeed {
                min: 0.01,
                max: 0.05,
            },
            ..small(field)
        };
        let g = flow_lines(field, &p).unwrap();
        let speed = g.attribute("speed").unwrap();
        let r: Vec<f32> = g.tubes.points().iter().map(|q| q.radius).collect();
        assert!(r.iter().all(|&r| (0.01..=0.05).contains(&r)));
        let slowest = (0..r.len())
            .min_by(|&a, &b| speed[a].total_cmp(&speed[b]))
            .unwrap();
        let fastest = (0..r.len())
            .max_by(|&a, &b| speed[a].total_cmp(&speed[b]))
            .unwrap();
        assert_eq!(r[slowest], 0.01);
        assert!((r[fastest] - 0.05).abs() < 1e-7);
        // Monotone in speed.
        let mut order: Vec<usize> = (0..r.len()).collect();
        order.sort_by(|&a, &b| speed[a].total_cmp(&speed[b]));
        assert!(order.windows(2).all(|w| r[w[0]] <= r[w[1]] + 1e-7));
    }
    let p = FlowParams {
        radius: RadiusRule::Constant(0.02),
        ..small(Field::Abc)
    };
    let g = flow_lines(Field::Abc, &p).unwrap();
    assert!(g.tubes.points().iter().all(|q| q.radius == 0.02));
}

#[test]
fn bad_parameters_are_typed_errors() {
    let p = small(Field::Abc);
    let err = |p: FlowParams| flow_lines(Field::Abc, &p).unwrap_err();
    assert!(matches!(
        err(FlowParams {
            steps: 0,
            ..p.clone()
        }),
        GenError::Parameter { name: "steps", .. }
    ));
    assert!(matches!(
        err(FlowParams {
            dt: 0.0,
            ..p.clone()
        }),
        GenError::Parameter { name: "dt", .. }
    ));
    assert!(matches!(
        err(FlowParams {
            radius: RadiusRule::Constant(-1.0),
            ..p.clone()
        }),
        GenError::Parameter { name: "radius", .. }
    ));
    assert!(matches!(
        err(FlowParams {
            radius: RadiusRule::BySpeed { min: 2.0, max: 1.0 },
            ..p.clone()
        }),
        GenError::Parameter { name: "radius", .. }
    ));
    assert!(matches!(
        err(FlowParams { lines: 1 << 31, steps: 3, ..p.clone() }),
        GenError::TooManyPoints { points } if points == 4u64 << 31
    ));
    assert_eq!(
        flow_lines(Field::Abc, &FlowParams { lines: 0, ..p })
            .unwrap()
            .tubes
            .len(),
        0
    );
    for f in Field::ALL {
        assert_eq!(f.name().parse::<Field>().unwrap(), f);
    }
    assert!("vortex".parse::<Field>().is_err());
}

//! The braking law's polyhedral viable sets and the supervisor's safe table: every state
//! sampled inside the sets' product passes the rule's rollout; the pruned sets are the same sets;
//! wherever the safe table gives a command the rule accepts it; a controller that never solves
//! is carried by the safe table inside every limit; a table of other limits is refused. In
//! 4-DoF and 6-DoF.

use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::{
    ChainPolytope, Request, Rung, SafeTable, SafetyRule, Supervisor, SupervisorError,
};
use mca_model::{Input, Output, PlatformModel, State};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn configs() -> [CueingConfig; 2] {
    let mut six = CueingConfig::default();
    six.model.platform.dof = 6;
    [CueingConfig::default(), six]
}

fn sets(cfg: &CueingConfig) -> Vec<ChainPolytope> {
    SafetyRule::new(cfg)
        .unwrap()
        .viable_polytopes()
        .expect("polytopes")
}

fn safe_table(cfg: &CueingConfig) -> SafeTable {
    mca_explicit::safe::for_model(&cfg.model, &sets(cfg), cfg.guard.max_mps2)
}

/// The box of `p`'s axis rows (a tilt's acceleration, which has none, within 50).
fn axis_box(p: &ChainPolytope) -> [f64; 3] {
    let mut bx = [50.0f64; 3];
    for (g, h) in &p.rows {
        for j in 0..3 {
            if g[j] != 0.0 && (0..3).all(|l| l == j || g[l] == 0.0) {
                bx[j] = bx[j].min(h / g[j].abs());
            }
        }
    }
    bx
}

/// A point of `p` by rejection from its box.
fn sample(p: &ChainPolytope, rng: &mut StdRng) -> [f64; 3] {
    let bx = axis_box(p);
    loop {
        let z = [0, 1, 2].map(|j| rng.random_range(-bx[j]..bx[j]));
        if p.contains(z, 0.0) {
            return z;
        }
    }
}

/// A state of the sets' product, each chain's point stretched by `stretch`.
fn state_in(sets: &[ChainPolytope], stretch: f64, rng: &mut StdRng) -> State {
    let mut x = State::zeros();
    for p in sets {
        let z = sample(p, rng);
        x[p.q] = z[0] * stretch;
        x[p.r] = z[1] * stretch;
        x[p.a] = z[2] * stretch;
    }
    x
}

#[test]
fn every_state_of_the_sets_has_a_way_to_stop() {
    for cfg in configs() {
        let rule = SafetyRule::new(&cfg).unwrap();
        let sets = sets(&cfg);
        assert_eq!(sets.len(), cfg.model.dof().nu());
        let mut rng = StdRng::seed_from_u64(7);
        for _ in 0..2000 {
            let x = state_in(&sets, 1.0, &mut rng);
            assert!(rule.inside(&x), "{x:?}");
            assert_eq!(rule.way_to_stop(&x), Ok(()), "{x:?}");
        }
    }
}

#[test]
fn a_state_outside_the_sets_may_have_no_way_to_stop() {
    // the sets are not the whole box: some states of the limits' box fail the rollout, and
    // none of those is inside the sets
    let cfg = CueingConfig::default();
    let rule = SafetyRule::new(&cfg).unwrap();
    let sets = sets(&cfg);
    let mut rng = StdRng::seed_from_u64(9);
    let mut refused = 0;
    for _ in 0..5000 {
        let x = state_in(&sets, 3.0, &mut rng);
        if rule.way_to_stop(&x).is_err() {
            refused += 1;
            let inside = sets
                .iter()
                .all(|p| p.contains([x[p.q], x[p.r], x[p.a]], 0.0));
            assert!(!inside, "{x:?}");
        }
    }
    assert!(refused > 0);
}

#[test]
fn pruning_keeps_the_same_set() {
    for cfg in configs() {
        let mut rng = StdRng::seed_from_u64(11);
        for p in sets(&cfg) {
            let pruned = mca_explicit::safe::prune(&p);
            assert!(pruned.rows.len() < p.rows.len() || p.rows.len() < 20);
            assert!(pruned.rows.iter().all(|r| p.rows.contains(r)));
            let bx = axis_box(&p);
            for _ in 0..20_000 {
                let z = [0, 1, 2].map(|j| rng.random_range(-1.5 * bx[j]..1.5 * bx[j]));
                assert_eq!(
                    pruned.contains(z, 1e-9),
                    p.contains(z, 1e-9),
                    "{z:?} (the chain of state {})",
                    p.q
                );
            }
        }
    }
}

#[test]
fn the_safe_tables_command_passes_the_rule() {
    for cfg in configs() {
        let t = safe_table(&cfg);
        let rule = SafetyRule::new(&cfg).unwrap();
        let sets = sets(&cfg);
        let ny = cfg.model.dof().ny();
        let mut rng = StdRng::seed_from_u64(3);
        let (mut given, mut n) = (0, 0);
        for k in 0..20_000 {
            // even samples in the sets' product, odd ones stretched (some leave it)
            let stretch = if k % 2 == 0 {
                1.0
            } else {
                rng.random_range(1.0..1.2)
            };
            let x = state_in(&sets, stretch, &mut rng);
            if !rule.inside(&x) {
                continue;
            }
            // references inside the table's box (the yaw rate's is pi rad/s)
            let r: Vec<f64> = (0..ny)
                .map(|i| {
                    let b = t.table.mpc.param_box[t.nx() + i].1.min(6.0);
                    rng.random_range(-b..b)
                })
                .collect();
            let (mut u, mut brake) = (Input::zeros(), Input::zeros());
            rule.law().command(&x, &mut brake);
            let ok = t.command(x.as_slice(), &r, brake.as_slice(), u.as_mut_slice());
            // in the product the braking law's command is in every chain's interval, so the
            // table gives one
            assert!(ok || k % 2 == 1, "{x:?}");
            // a chain outside its set takes the braking law's input, which is certified only
            // where the braking law's own command passes (a state reached by admissible
            // commands): there the mixed command must pass too
            if ok && rule.check(&x, &brake).is_ok() {
                assert_eq!(rule.check(&x, &u), Ok(()), "{x:?} {u:?}");
                given += usize::from(k % 2 == 1);
            }
            n += usize::from(k % 2 == 1);
        }
        assert!(given > 0 && given < n, "{given} of {n}");
    }
}

#[test]
fn a_controller_that_never_solves_is_carried_by_the_safe_table() {
    for cfg in configs() {
        let mut sup = Supervisor::new(&cfg, cfg.horizon()).unwrap();
        sup.set_safe_table(safe_table(&cfg)).unwrap();
        let model = PlatformModel::new(&cfg.model);
        let rule = SafetyRule::new(&cfg).unwrap();
        let mut ctrl = mca_cueing::testing::NeverSolves;
        let mut x = State::zeros();
        let mut u = Input::zeros();
        let ny = cfg.model.dof().ny();
        let (mut safe, mut cue) = (0, 0.0f64);
        for k in 0..3000 {
            let t = k as f64 * 0.01;
            let mut r = Output::zeros();
            for i in 0..ny {
                r[i] = 2.0 * (0.7 * t + i as f64).sin();
            }
            let window = vec![r; cfg.horizon() + 1];
            let (_, rep) = sup.step(&mut ctrl, &x, &window, true, Request::None, &mut u);
            assert!(rep.admissible, "step {k}");
            assert_eq!(rule.check(&x, &u), Ok(()), "step {k}");
            if rep.rung == Rung::SafeTable {
                safe += 1;
                cue = cue.max(u.amax());
            }
            x = model.step(&x, &u);
            assert!(rule.inside(&x), "step {k}: {x:?}");
        }
        // the safe table drives (the braking law alone would send no cue)
        assert!(safe > 2000, "{safe}");
        assert!(cue > 0.1, "{cue}");
    }
}

#[test]
fn a_table_of_other_limits_is_refused() {
    let cfg = CueingConfig::default();
    let mut other = cfg.clone();
    other.model.limits.displacement_radius_m = 0.4;
    let mut sup = Supervisor::new(&cfg, cfg.horizon()).unwrap();
    match sup.set_safe_table(safe_table(&other)) {
        Err(SupervisorError::SafeTable(m)) => assert!(m.contains("not this rule's"), "{m}"),
        e => panic!("{e:?}"),
    }
    let [_, six] = configs();
    assert!(matches!(
        sup.set_safe_table(safe_table(&six)),
        Err(SupervisorError::SafeTable(_))
    ));
    // its input bounds, into which the projection clamps, must be the limits' own
    let mut wide = safe_table(&cfg);
    wide.table.mpc.u_bounds[0].1 *= 2.0;
    match sup.set_safe_table(wide) {
        Err(SupervisorError::SafeTable(m)) => assert!(m.contains("input bounds"), "{m}"),
        e => panic!("{e:?}"),
    }
    assert!(sup.safe_table().is_none());
    assert!(sup.set_safe_table(safe_table(&cfg)).is_ok());
}

#[test]
fn the_safe_table_is_its_qps_solution() {
    // the table's law against Clarabel on the same mpQP, at random parameters of its box
    for cfg in configs() {
        let sets = sets(&cfg);
        let t = mca_explicit::safe::for_model(&cfg.model, &sets, cfg.guard.max_mps2);
        let (_, qp) = mca_explicit::safe::problem_for_model(&cfg.model, &sets, cfg.guard.max_mps2);
        let r = mca_explicit::check::compare(&t.table, &qp, 500, 5);
        assert_eq!(r.feasible_inside, 500);
        assert!(r.failures().is_empty(), "{:?}", r.failures());
        assert!(r.max_u_diff < 1e-7, "{}", r.max_u_diff);
    }
}

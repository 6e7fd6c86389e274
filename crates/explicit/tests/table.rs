//! The explicit table against the online QP (Clarabel), brute force, a coupled problem, and its
//! file format.

use mca_explicit::assemble::assemble;
use mca_explicit::{build, mpqp, Condense, LinearMpc, Lookup, MpQp, Table, TableError};
use mca_model::ModelConfig;
use mca_table::ExplicitConfig;
use proptest::prelude::*;
use std::sync::OnceLock;

fn paper() -> &'static (LinearMpc, MpQp, Table) {
    static T: OnceLock<(LinearMpc, MpQp, Table)> = OnceLock::new();
    T.get_or_init(|| {
        let mpc = LinearMpc::paper(&ModelConfig::default(), &ExplicitConfig::default());
        let qp = mpc.condense();
        let table = build(&mpc, &mut |_| {});
        (mpc, qp, table)
    })
}

fn param(qp: &MpQp, unit: &[f64]) -> Vec<f64> {
    qp.param_box
        .iter()
        .zip(unit)
        .map(|(&(lo, hi), &t)| lo + (hi - lo) * t)
        .collect()
}

/// Compares the table with the oracle at `p`; returns whether the QP was feasible.
fn check_point(qp: &MpQp, table: &Table, p: &[f64]) -> Result<bool, TestCaseError> {
    let mut u = vec![f64::NAN; table.n_u];
    let look = table.evaluate(p, &mut u);
    match qp.solve_oracle(p) {
        Some((u_ref, obj_ref)) => {
            prop_assert!(
                matches!(look, Lookup::Inside(_)),
                "feasible p outside: {:?}",
                p
            );
            let obj = qp.objective(p, &u);
            // by the objective (relative 1e-9) and the first input (1e-6): the spec's note on
            // the weak last-step rotational inputs
            prop_assert!(
                (obj - obj_ref).abs() <= 1e-9 * obj_ref.abs().max(1.0),
                "objective {} vs {} at {:?}",
                obj,
                obj_ref,
                p
            );
            let nu0 = table.mpc.nu();
            for j in 0..nu0 {
                prop_assert!(
                    (u[j] - u_ref[j]).abs() <= 1e-6,
                    "u0[{}] {} vs {}",
                    j,
                    u[j],
                    u_ref[j]
                );
            }
            Ok(true)
        }
        None => {
            prop_assert_eq!(look, Lookup::Outside, "infeasible p inside: {:?}", p);
            Ok(false)
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    #[test]
    fn table_equals_the_online_qp(unit in proptest::collection::vec(0.0f64..1.0, 10)) {
        let (_, qp, table) = paper();
        check_point(qp, table, &param(qp, &unit))?;
    }
}

#[test]
fn both_feasible_and_infeasible_parameters_are_sampled() {
    // guard for the proptest: the box holds both kinds in fair shares
    let (_, qp, table) = paper();
    let mut feasible = 0;
    let n = 400;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..n {
        let unit: Vec<f64> = (0..10)
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        if check_point(qp, table, &param(qp, &unit)).unwrap() {
            feasible += 1;
        }
    }
    assert!(
        feasible > n / 50 && feasible < n * 49 / 50,
        "{feasible} of {n} feasible"
    );
}

/// Every active set up to the number of variables, kept where its critical region is
/// full-dimensional: an independent count of the regions.
fn brute_force(qp: &MpQp) -> usize {
    let blocks = mpqp::solve(qp, &mut |_| {});
    let mut total = 0;
    for b in &blocks {
        // rebuild a block-local mpQP and enumerate
        let sub = MpQp {
            h: nalgebra::DMatrix::from_fn(b.u_idx.len(), b.u_idx.len(), |r, c| {
                qp.h[(b.u_idx[r], b.u_idx[c])]
            }),
            f: nalgebra::DMatrix::from_fn(b.u_idx.len(), b.p_idx.len(), |r, c| {
                qp.f[(b.u_idx[r], b.p_idx[c])]
            }),
            f0: nalgebra::DVector::zeros(b.u_idx.len()),
            g: nalgebra::DMatrix::from_fn(b.rows.len(), b.u_idx.len(), |r, c| {
                qp.g[(b.rows[r], b.u_idx[c])]
            }),
            w: nalgebra::DVector::from_fn(b.rows.len(), |r, _| qp.w[b.rows[r]]),
            s: nalgebra::DMatrix::from_fn(b.rows.len(), b.p_idx.len(), |r, c| {
                qp.s[(b.rows[r], b.p_idx[c])]
            }),
            param_box: b.p_idx.iter().map(|&l| qp.param_box[l]).collect(),
        };
        let sets = mpqp::enumerate_all(&sub);
        // every region the explorer found is an optimal active set of the brute force
        for r in &b.regions {
            assert!(
                sets.contains(&r.active),
                "{:?} not found by brute force",
                r.active
            );
        }
        // every brute-force region is covered by explored regions with the same law (several
        // active sets can describe one region where a constraint is weakly active throughout)
        for a in &sets {
            let r = mpqp::region_of(&sub, a).expect("brute-force region");
            let cover = b
                .regions
                .iter()
                .find(|f| mpqp::inside(f, &r.centre, 1e-9))
                .unwrap_or_else(|| panic!("brute-force region {a:?} not covered"));
            let q = nalgebra::DVector::from_vec(r.centre.clone());
            let u1 = &r.k_mat * &q + &r.k_vec;
            let u2 = &cover.k_mat * &q + &cover.k_vec;
            assert!(
                (&u1 - &u2).amax() < 1e-8,
                "{a:?} (radius {:e}, centre {:?}) and {:?} disagree: {u1:?} vs {u2:?}, oracle {:?}",
                r.radius,
                r.centre,
                cover.active,
                sub.solve_oracle(&{
                    let c: Vec<f64> = sub
                        .param_box
                        .iter()
                        .zip(&r.centre)
                        .map(|(&(lo, hi), q)| 0.5 * (lo + hi) + 0.5 * (hi - lo) * q)
                        .collect();
                    c
                })
                .map(|x| x.0)
            );
        }
        total += b.regions.len();
    }
    total
}

#[test]
fn regions_agree_with_brute_force_enumeration() {
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    cfg.horizon = 1;
    let n1 = brute_force(&LinearMpc::paper(&model, &cfg).condense());
    assert!(n1 > 4);
    cfg.horizon = 2;
    let n2 = brute_force(&LinearMpc::paper(&model, &cfg).condense());
    assert!(n2 > n1);
}

#[test]
fn coupled_problem_gives_the_laws_of_its_blocks() {
    // rotate the state coordinates so that the channels mix: x = T z with T mixing omega_long and
    // omega_lat, theta_long and theta_lat, ...; the problem in z is one coupled block
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    cfg.horizon = 1;
    let mpc = LinearMpc::paper(&model, &cfg);
    let (c, s) = (0.6f64, 0.8f64);
    let mut t = nalgebra::DMatrix::identity(8, 8);
    for i in 0..4 {
        t[(i, i)] = c;
        t[(i, i + 4)] = -s;
        t[(i + 4, i)] = s;
        t[(i + 4, i + 4)] = c;
    }
    let t_inv = t.transpose();
    let mut rotated = mpc.clone();
    rotated.a = &t_inv * &mpc.a * &t;
    rotated.b = &t_inv * &mpc.b;
    rotated.c = &mpc.c * &t;
    // state bounds are on x = T z: express them as a wrapper problem is not linear in boxes, so
    // compare on the condensed mpQP directly: substitute p_x = T p_z into the block problem
    let qp = mpc.condense();
    let mut pz_map = nalgebra::DMatrix::identity(10, 10);
    pz_map.view_mut((0, 0), (8, 8)).copy_from(&t);
    let coupled = MpQp {
        f: &qp.f * &pz_map,
        s: &qp.s * &pz_map,
        param_box: {
            // a box in z that maps inside the original box: shrink by the rotation's spread
            let mut b = qp.param_box.clone();
            for i in 0..4 {
                let r = qp.param_box[i].1.min(qp.param_box[i + 4].1) / (c + s);
                b[i] = (-r, r);
                b[i + 4] = (-r, r);
            }
            b
        },
        ..qp.clone()
    };
    let blocks = mpqp::blocks(&coupled);
    assert_eq!(blocks.len(), 1, "the rotation couples the channels");
    let t_coupled = assemble(&rotated, &mpqp::solve(&coupled, &mut |_| {}), 0.0);
    let t_blocks = build(&mpc, &mut |_| {});
    assert_eq!(t_blocks.blocks.len(), 2);
    let mut inside = 0;
    for i in 0..3000 {
        let unit: Vec<f64> = (0..10)
            .map(|j| ((i * 31 + j * 17 + i * j) % 1009) as f64 / 1009.0)
            .collect();
        let pz = param(&coupled, &unit);
        let pzv = nalgebra::DVector::from_vec(pz.clone());
        let px: Vec<f64> = (&pz_map * pzv).iter().copied().collect();
        let mut uc = vec![0.0; t_coupled.n_u];
        let mut ub = vec![0.0; t_blocks.n_u];
        let lc = t_coupled.evaluate(&pz, &mut uc);
        let lb = t_blocks.evaluate(&px, &mut ub);
        assert_eq!(
            matches!(lc, Lookup::Inside(_)),
            matches!(lb, Lookup::Inside(_)),
            "at {pz:?}"
        );
        if matches!(lc, Lookup::Inside(_)) {
            inside += 1;
            for j in 0..uc.len() {
                assert!(
                    // the coupled laws are the blocks' laws composed with the rotation: equal up
                    // to the rounding of solving a 4x4 instead of two 2x2 KKT systems (~1e-12);
                    // 1e-7 leaves room and still catches a wrong law (differences of order 1)
                    (uc[j] - ub[j]).abs() <= 1e-7 * (1.0 + ub[j].abs()),
                    "u[{j}] {} vs {}",
                    uc[j],
                    ub[j]
                );
            }
        }
    }
    assert!(inside > 100, "{inside}");
}

#[test]
fn file_round_trip_and_refusals() {
    let (mpc, _, table) = paper();
    let dir = std::env::temp_dir().join(format!("mca-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.mcat");
    table.save(&path).unwrap();
    let back = Table::load(&path, mpc).unwrap();
    assert_eq!(&back, table);

    // another configuration
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    cfg.horizon = 3;
    let e = Table::load(&path, &LinearMpc::paper(&model, &cfg)).unwrap_err();
    assert!(matches!(e, TableError::Config { .. }), "{e}");
    assert!(e.to_string().contains("horizon 2 (expected 3)"), "{e}");

    let bytes = std::fs::read(&path).unwrap();
    // wrong version
    let mut v = bytes.clone();
    v[8] = 9;
    let e = Table::from_bytes(&v, "x").unwrap_err();
    assert!(matches!(e, TableError::Version { found: 9, .. }), "{e}");
    // a flipped byte anywhere in the payload
    for pos in [20, bytes.len() / 2, bytes.len() - 1] {
        let mut c = bytes.clone();
        c[pos] ^= 0x10;
        let e = Table::from_bytes(&c, "x").unwrap_err();
        assert!(matches!(e, TableError::Corrupt(_)), "byte {pos}: {e}");
    }
    // not a table
    assert!(matches!(
        Table::from_bytes(b"hello world, not a table", "x"),
        Err(TableError::NotATable(_))
    ));
}

fn resummed(mut bytes: Vec<u8>) -> Vec<u8> {
    let sum = mca_model::checksum::fnv1a(&bytes[20..]);
    bytes[12..20].copy_from_slice(&sum.to_le_bytes());
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// A mutated, re-summed table file is refused with an error or, where it decodes into a
    /// valid table, looked up without a panic.
    #[test]
    fn mutated_files_never_panic(
        pos in 0usize..1_000_000,
        byte in any::<u8>(),
        pos2 in 0usize..1_000_000,
        byte2 in any::<u8>(),
        unit in proptest::collection::vec(-0.2f64..1.2, 10),
    ) {
        let (_, qp, table) = paper();
        let mut bytes = table.to_bytes();
        let n = bytes.len() - 20;
        bytes[20 + pos % n] = byte;
        bytes[20 + pos2 % n] = byte2;
        let bytes = resummed(bytes);
        match Table::from_bytes(&bytes, "mutated.mcat") {
            Ok(t) => {
                let p = param(qp, &unit);
                let mut u = vec![0.0; t.n_u];
                let _ = t.evaluate(&p, &mut u);
                let _ = t.to_bytes();
            }
            Err(e) => prop_assert!(e.to_string().contains("mutated.mcat")),
        }
    }
}

#[test]
fn a_decoded_table_with_a_bad_index_is_refused_by_name() {
    let (_, _, table) = paper();
    let mut t = table.clone();
    t.blocks[0].regions[3].law = 1_000_000;
    let e = Table::from_bytes(&t.to_bytes(), "bad.mcat")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.mcat") && e.contains("block 0") && e.contains("region 3"),
        "{e}"
    );
    let mut t = table.clone();
    t.blocks[1].refs[0] = 0;
    let e = Table::from_bytes(&t.to_bytes(), "bad.mcat")
        .unwrap_err()
        .to_string();
    assert!(e.contains("block 1") && e.contains("reference 0"), "{e}");
    let mut t = table.clone();
    if let Some(mca_table::Node::Split { left, .. }) = t.blocks[0]
        .tree
        .iter_mut()
        .find(|n| matches!(n, mca_table::Node::Split { .. }))
    {
        *left = 0;
    }
    let e = Table::from_bytes(&t.to_bytes(), "bad.mcat")
        .unwrap_err()
        .to_string();
    assert!(e.contains("tree node"), "{e}");
    // the built table itself is valid
    assert!(table.validate().is_ok());
}

/// The k-d tree stays compact where bounding boxes overlap (Np_e = 4 on the default box: a
/// million nodes and 204 MB before; docs/decisions.md D16), and a lookup through it finds what a
/// search of every region finds.
#[test]
fn the_tree_is_compact_and_agrees_with_a_full_search() {
    let (model, mut cfg) = (ModelConfig::default(), ExplicitConfig::default());
    cfg.horizon = 4;
    let table = build(&LinearMpc::paper(&model, &cfg), &mut |_| {});
    let bytes = table.to_bytes().len();
    assert!(bytes < 20_000_000, "{bytes} bytes");
    let mut flat = table.clone();
    for b in &mut flat.blocks {
        assert!(!b.tree.is_empty());
        assert!(
            b.tree.len() < 20 * b.regions.len(),
            "{} nodes",
            b.tree.len()
        );
        b.tree.clear();
        b.leaf_regions.clear();
    }
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut u1, mut u2) = (vec![0.0; table.n_u], vec![0.0; table.n_u]);
    let mut inside = 0;
    for _ in 0..4000 {
        let p: Vec<f64> = table
            .mpc
            .param_box
            .iter()
            .map(|&(lo, hi)| 0.5 * (lo + hi) + 0.5 * (hi - lo) * rnd())
            .collect();
        let a = table.evaluate(&p, &mut u1);
        let b = flat.evaluate(&p, &mut u2);
        assert_eq!(
            matches!(a, Lookup::Inside(_)),
            matches!(b, Lookup::Inside(_)),
            "{p:?}"
        );
        if matches!(a, Lookup::Inside(_)) {
            inside += 1;
            // on a shared facet two regions may both hold: their laws agree there
            let d = u1
                .iter()
                .zip(&u2)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(d < 1e-6, "{d} at {p:?}");
        }
    }
    assert!(inside > 100, "{inside} inside");
}

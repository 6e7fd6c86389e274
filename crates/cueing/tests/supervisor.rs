//! The supervisor: each rung of the fallback chain and each state transition triggered on purpose
//! (with a scripted controller), the braking law's rest set and recursive admissibility, and the
//! real controllers under faults that used to throw the platform out of its workspace.

use std::time::Duration;

use mca_cueing::config::CueingConfig;
use mca_cueing::nmpc::{NmpcController, WarmStart};
use mca_cueing::supervisor::{
    BrakingLaw, Cause, InputGuard, Request, Rung, SafetyRule, Supervisor, SupervisorState,
};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::{Controller, StepReport, StepStatus};
use mca_implicit::{Mode, NmpcSettings};
use mca_model::{ix, Constraints, Input, Output, PlatformModel, State};

/// A controller whose outcome the test sets.
struct Scripted {
    status: StepStatus,
    command: Input,
    table: Option<Input>,
    plan: Option<Input>,
    resets: usize,
}

impl Scripted {
    fn new(status: StepStatus, command: Input) -> Self {
        Self {
            status,
            command,
            table: None,
            plan: None,
            resets: 0,
        }
    }
}

impl Controller for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn step(&mut self, _x: &State, _r: &[Output], u: &mut Input) -> StepReport {
        *u = self.command;
        StepReport::simple(self.status, false)
    }
    fn reset(&mut self) {
        self.resets += 1;
    }
    fn fallback(&mut self, rung: Rung, _x: &State, u: &mut Input) -> bool {
        let v = match rung {
            Rung::Table => self.table,
            Rung::PreviousPlan => self.plan,
            _ => None,
        };
        if let Some(v) = v {
            *u = v;
        }
        v.is_some()
    }
}

fn cfg() -> CueingConfig {
    CueingConfig::default()
}

/// The command sent is finite, inside the input bounds, and the next state inside the limits.
fn assert_safe(cfg: &CueingConfig, x: &State, u: &Input) {
    let cons = Constraints::new(&cfg.model);
    assert!(u.iter().all(|v| v.is_finite()), "{u:?}");
    assert_eq!(cons.max_input_violation(u), 0.0, "{u:?}");
    let x1 = PlatformModel::new(&cfg.model).step(x, u);
    let (v, c) = cons.max_state_violation(&x1);
    assert!(v <= cfg.supervisor.tolerance, "{} by {v}", c.name());
}

/// A state moving fast towards the workspace edge: surge 0.2 m at 0.2 m/s.
fn moving() -> State {
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.2;
    x[ix::V_LONG] = 0.1;
    x
}

/// A command that throws the platform out: full surge acceleration.
fn runaway() -> Input {
    mca_model::planar_input(5.0, 0.0, 0.0, 0.0)
}

fn one_step(c: &mut dyn Controller, x: &State) -> (Input, Rung, bool) {
    one_step_with(&cfg(), c, x)
}

fn one_step_with(cfg: &CueingConfig, c: &mut dyn Controller, x: &State) -> (Input, Rung, bool) {
    let cfg = cfg.clone();
    let mut sup = Supervisor::new(&cfg, 50).unwrap();
    let mut u = Input::zeros();
    let (_, r) = sup.step(
        c,
        x,
        &[mca_model::planar(1.0, 1.0)],
        true,
        Request::None,
        &mut u,
    );
    assert_safe(&cfg, x, &u);
    (u, r.rung, r.admissible)
}

#[test]
fn each_rung_of_the_chain() {
    let x = moving();
    let small = mca_model::planar_input(-0.1, 0.0, 0.0, 0.0);
    let cases = [
        // (status, command, table, plan) -> rung
        (StepStatus::Converged, small, None, None, Rung::Primary),
        (StepStatus::Ok, small, None, None, Rung::Primary),
        (StepStatus::Deadline, small, None, None, Rung::BestIterate),
        (
            StepStatus::MaxIterations,
            small,
            None,
            None,
            Rung::BestIterate,
        ),
        (StepStatus::Stalled, small, None, None, Rung::BestIterate),
        // a stalled solve's iterate that breaks the rule: the table
        (
            StepStatus::Stalled,
            runaway(),
            Some(small),
            None,
            Rung::Table,
        ),
        // the best iterate breaks the rule: the table
        (
            StepStatus::Deadline,
            runaway(),
            Some(small),
            None,
            Rung::Table,
        ),
        // an unusable solve: its command is not even tried
        (
            StepStatus::Infeasible,
            small,
            Some(small * 0.5),
            None,
            Rung::Table,
        ),
        // the table's law breaks the rule too: the previous plan
        (
            StepStatus::NonFinite,
            small,
            Some(runaway()),
            Some(small),
            Rung::PreviousPlan,
        ),
        // nothing admissible: the braking law
        (
            StepStatus::Converged,
            runaway(),
            Some(runaway()),
            Some(runaway()),
            Rung::Brake,
        ),
        (StepStatus::Infeasible, small, None, None, Rung::Brake),
    ];
    // the table's law and the plan's input as they are (their blends toward the braking law:
    // the next tests)
    let mut plain = cfg();
    plain.supervisor.table_blend = false;
    plain.supervisor.plan_blend = false;
    for (status, command, table, plan, want) in cases {
        let mut c = Scripted::new(status, command);
        c.table = table;
        c.plan = plan;
        let (u, rung, ok) = one_step_with(&plain, &mut c, &x);
        assert_eq!(rung, want, "{status:?}");
        assert!(ok);
        if want == Rung::Brake {
            let mut b = Input::zeros();
            SafetyRule::new(&cfg()).unwrap().law().command(&x, &mut b);
            assert_eq!(u, b);
        }
    }
}

/// At rest, where full surge acceleration would leave the braking circle, a controller that
/// does not solve and whose `rung` (the table or the previous plan) offers that acceleration:
/// the rung sends it blended toward the braking law, `brake + a (candidate - brake)` with `a`
/// a share in sixteenths that the rule accepts and that keeps some of the candidate's cue.
/// Returns the controller and the braking law's command there.
fn assert_sent_blended(rung: Rung) -> (Scripted, Input) {
    let x = State::zeros();
    let cfg = cfg();
    let rule = SafetyRule::new(&cfg).unwrap();
    let mut brake = Input::zeros();
    rule.law().command(&x, &mut brake);
    // the candidate alone breaks the rule here
    assert!(rule.check(&x, &runaway()).is_err());
    let mut c = Scripted::new(StepStatus::Infeasible, Input::zeros());
    match rung {
        Rung::Table => {
            c.table = Some(runaway());
            c.plan = Some(Input::zeros());
        }
        _ => c.plan = Some(runaway()),
    }
    let (u, sent, ok) = one_step(&mut c, &x);
    assert_eq!(sent, rung);
    assert!(ok);
    assert!(rule.check(&x, &u).is_ok());
    let a = (u[0] - brake[0]) / (runaway()[0] - brake[0]);
    assert!(a > 0.0 && a < 1.0, "{a}");
    assert!((a * 16.0 - (a * 16.0).round()).abs() < 1e-9, "{a}");
    assert!(
        (u - (brake + (runaway() - brake) * a)).amax() < 1e-12,
        "{u:?}"
    );
    // more surge acceleration than the braking law's
    assert!(u[0] > brake[0], "{u:?} against {brake:?}");
    (c, brake)
}

#[test]
fn a_refused_table_law_is_sent_blended_toward_the_braking_law() {
    let (mut c, _) = assert_sent_blended(Rung::Table);
    // and without the blend, the previous plan
    let mut plain = cfg();
    plain.supervisor.table_blend = false;
    let (_, rung, _) = one_step_with(&plain, &mut c, &State::zeros());
    assert_eq!(rung, Rung::PreviousPlan);
}

#[test]
fn a_refused_previous_plan_is_sent_blended_toward_the_braking_law() {
    let (mut c, brake) = assert_sent_blended(Rung::PreviousPlan);
    let x = State::zeros();
    // without the blend, the braking law
    let mut plain = cfg();
    plain.supervisor.plan_blend = false;
    let (u, rung, _) = one_step_with(&plain, &mut c, &x);
    assert_eq!(rung, Rung::Brake);
    assert_eq!(u, brake);
    // a plan that is not finite is never sent, blended or not
    c.plan = Some(mca_model::planar_input(f64::NAN, 0.0, 0.0, 0.0));
    let (u, rung, _) = one_step(&mut c, &x);
    assert_eq!(rung, Rung::Brake);
    assert_eq!(u, brake);
}

/// What a closed loop of 30 s sent on `rung`: a controller that never solves, and on that
/// rung (the table or the previous plan) a candidate that asks more than the platform can take
/// (in 4-DoF heave's and yaw's pinned at 0 as the configuration's are). Every command passes
/// the rule and keeps the state inside the limits (and the legs inside their stroke, with
/// `nmpc.leg_limits`). Returns the steps sent on the rung, those of them where the candidate
/// alone was refused (sent blended), the largest felt force or yaw rate on the rung, and the
/// steps per rung and state.
fn on_a_refused_rung(
    cfg: &CueingConfig,
    rung: Rung,
) -> (usize, usize, f64, std::collections::BTreeMap<String, usize>) {
    let model = PlatformModel::new(&cfg.model);
    let rule = SafetyRule::new(cfg).unwrap();
    let mut sup = Supervisor::new(cfg, 50).unwrap();
    let mut x = State::zeros();
    let (mut sent, mut blended, mut cue) = (0, 0, 0.0f64);
    let mut rungs = std::collections::BTreeMap::new();
    for k in 0..3000 {
        let t = k as f64 * cfg.model.platform.ts_s;
        let mut c = Scripted::new(StepStatus::Infeasible, Input::zeros());
        let mut p = Input::from([
            2.0 * (0.7 * t).sin(),
            1.0 * (0.9 * t).cos(),
            -2.0 * (0.3 * t).sin(),
            1.0 * (1.1 * t).sin(),
            2.0 * (1.3 * t).sin(),
            1.0 * (0.5 * t).cos(),
        ]);
        for v in p.iter_mut().skip(cfg.model.dof().nu()) {
            *v = 0.0;
        }
        match rung {
            Rung::Table => c.table = Some(p),
            _ => c.plan = Some(p),
        }
        let mut u = Input::zeros();
        let (_, r) = sup.step(
            &mut c,
            &x,
            &[mca_model::Output::from([1.0, -1.0, 0.5, 0.1])],
            true,
            Request::None,
            &mut u,
        );
        assert!(r.admissible, "step {k}");
        assert!(rule.check(&x, &u).is_ok(), "step {k}");
        assert_safe(cfg, &x, &u);
        let refused = rule.check(&x, &p).is_err();
        x = model.step(&x, &u);
        assert!(rule.inside(&x), "step {k}: {x:?}");
        *rungs
            .entry(format!("{:?}/{:?}", r.rung, r.state))
            .or_insert(0) += 1;
        if r.rung == rung {
            sent += 1;
            blended += usize::from(refused);
            cue = cue.max(model.output(&x).amax());
        }
    }
    (sent, blended, cue, rungs)
}

/// A controller that never solves and whose previous plan always asks for more than the
/// platform can take, in 4-DoF and in 6-DoF with the legs: the blended plan is sent on many
/// steps with some cue in it, every limit kept.
#[test]
fn an_always_refused_plan_blended_keeps_every_limit_in_closed_loop() {
    let mut six = cfg();
    six.model.platform.dof = 6;
    six.nmpc.leg_limits = true;
    for cfg in [cfg(), six] {
        let (_, blended, cue, rungs) = on_a_refused_rung(&cfg, Rung::PreviousPlan);
        // a plan rung in a row is a fallback: `max_fallbacks` of them wash out, so each
        // engagement sends at most 50 before it parks and engages again
        assert!(
            blended > 20,
            "{} DoF: {blended} plan steps blended, {rungs:?}",
            cfg.model.platform.dof
        );
        assert!(cue > 0.1, "{cue}");
    }
}

#[test]
fn an_always_refused_table_law_blended_keeps_every_limit_in_closed_loop() {
    // every step falls to the table rung or below, and the platform stays inside its limits
    // throughout
    let (sent, _, cue, rungs) = on_a_refused_rung(&cfg(), Rung::Table);
    assert!(sent > 100, "{sent} table steps, {rungs:?}");
    assert!(cue > 0.1, "{cue}");
}

#[test]
fn a_non_finite_command_is_never_sent() {
    let mut c = Scripted::new(
        StepStatus::Converged,
        mca_model::planar_input(f64::NAN, 0.0, f64::INFINITY, 0.0),
    );
    let (_, rung, _) = one_step(&mut c, &moving());
    assert_eq!(rung, Rung::Brake);
}

#[test]
fn the_held_runaway_command_is_refused_every_step() {
    // a controller that keeps its last command (the defect this supervisor exists for): the
    // platform stays inside its limits for 20 s
    let cfg = cfg();
    let model = PlatformModel::new(&cfg.model);
    let mut c = Scripted::new(
        StepStatus::Converged,
        mca_model::planar_input(2.0, 0.3, -2.0, -0.3),
    );
    let mut sup = Supervisor::new(&cfg, 50).unwrap();
    let mut x = State::zeros();
    let mut u = Input::zeros();
    let mut refused = 0;
    for _ in 0..2000 {
        let (_, r) = sup.step(
            &mut c,
            &x,
            &[mca_model::planar(1.0, 1.0)],
            true,
            Request::None,
            &mut u,
        );
        assert_safe(&cfg, &x, &u);
        refused += usize::from(r.rung != Rung::Primary);
        x = model.step(&x, &u);
    }
    assert!(refused > 100, "{refused}");
}

#[test]
fn braking_law_rests_and_stays_admissible_from_every_certified_state() {
    // recursive admissibility: from a state whose way to stop is certified, the braking law's
    // command is admissible, step after step, until rest
    let cfg = cfg();
    let rule = SafetyRule::new(&cfg).unwrap();
    let law = rule.law();
    let model = PlatformModel::new(&cfg.model);
    let mut certified = 0;
    for seed in 0..200u64 {
        let mut x = State::zeros();
        let h = |i: u64| ((seed * 7919 + i * 104_729) % 1000) as f64 / 500.0 - 1.0;
        x[ix::S_LONG] = 0.3 * h(1);
        x[ix::S_LAT] = 0.3 * h(2);
        x[ix::V_LONG] = 0.1 * h(3);
        x[ix::V_LAT] = 0.1 * h(4);
        x[ix::THETA_LONG] = 0.4 * h(5);
        x[ix::THETA_LAT] = 0.4 * h(6);
        x[ix::OMEGA_LONG] = 0.04 * h(7);
        x[ix::OMEGA_LAT] = 0.03 * h(8);
        x[ix::A_LONG_TRAN] = 0.2 * h(9);
        x[ix::A_LONG_ROT] = 0.5 * h(10);
        if !(rule.inside(&x) && rule.way_to_stop(&x).is_ok()) {
            continue;
        }
        certified += 1;
        let mut u = Input::zeros();
        let mut k = 0;
        while !law.at_rest(&x) {
            law.command(&x, &mut u);
            assert!(rule.check(&x, &u).is_ok(), "seed {seed}, step {k}");
            x = model.step(&x, &u);
            k += 1;
            assert!(k < 3000, "seed {seed}: no rest in 30 s");
        }
        // and from the rest set the law keeps every limit and decays (its slowest mode,
        // about 0.6/s, takes 5 s down to a twentieth; a third is asked)
        let entry = x.amax();
        for _ in 0..500 {
            law.command(&x, &mut u);
            x = model.step(&x, &u);
            assert!(rule.inside(&x), "seed {seed}");
        }
        assert!(
            x.amax() <= entry / 3.0,
            "seed {seed}: {} from {entry}",
            x.amax()
        );
    }
    assert!(certified > 50, "{certified}");
}

#[test]
fn braking_law_of_the_defaults_exists_and_its_rest_set_is_not_empty() {
    let law = BrakingLaw::new(&cfg()).unwrap();
    let rest = law.rest_set();
    for chain in &rest[..4] {
        assert!(chain.iter().all(|w| *w > 0.0 && w.is_finite()), "{chain:?}");
    }
    // 4-DoF holds heave and yaw at 0: their rest is the point
    assert_eq!(rest[4..], [[0.0; 3]; 2]);
    assert!(law.at_rest(&State::zeros()));
    let mut x = State::zeros();
    x[mca_model::ix::PSI] = 1e-9;
    assert!(!law.at_rest(&x));
    // 6-DoF: every chain has a box, and heave and yaw brake inside their limits
    let mut six = cfg();
    six.model.platform.dof = 6;
    let law = BrakingLaw::new(&six).unwrap();
    for chain in law.rest_set() {
        assert!(chain.iter().all(|w| *w > 0.0 && w.is_finite()), "{chain:?}");
    }
    let rule = SafetyRule::new(&six).unwrap();
    let model = PlatformModel::new(&six.model);
    let mut x = State::zeros();
    x[mca_model::ix::S_VERT] = 0.2;
    x[mca_model::ix::V_VERT] = 0.1;
    x[mca_model::ix::PSI] = -0.3;
    x[mca_model::ix::OMEGA_YAW] = -0.2;
    assert!(rule.inside(&x) && rule.way_to_stop(&x).is_ok());
    let mut u = Input::zeros();
    for _ in 0..1500 {
        law.command(&x, &mut u);
        assert!(rule.check(&x, &u).is_ok());
        x = model.step(&x, &u);
    }
    assert!(law.at_rest(&x), "{x:?}");
}

fn run(
    sup: &mut Supervisor,
    c: &mut dyn Controller,
    x: &mut State,
    steps: usize,
    input: impl Fn(usize) -> (Output, bool, Request),
) -> Vec<(f64, SupervisorState, SupervisorState, Cause)> {
    let cfg = cfg();
    let model = PlatformModel::new(&cfg.model);
    let mut u = Input::zeros();
    let mut events = Vec::new();
    for k in 0..steps {
        let (r, fresh, req) = input(k);
        let (_, rep) = sup.step(c, x, &[r], fresh, req, &mut u);
        assert_safe(&cfg, x, &u);
        for t in rep.earlier.into_iter().chain([rep.transition]).flatten() {
            events.push((t.t, t.from, t.to, t.cause));
        }
        *x = model.step(x, &u);
    }
    events
}

#[test]
fn every_transition() {
    use SupervisorState as S;
    let mut cfg = cfg();
    cfg.supervisor.start_engaged = false;
    let mut sup = Supervisor::new(&cfg, 50).unwrap();
    let mut w = ClassicalWashout::new(&cfg);
    let mut x = State::zeros();
    let r = mca_model::planar(0.5, -0.5);
    // idle -> engaging at once, engaging -> engaged after the 1 s ramp
    let e = run(&mut sup, &mut w, &mut x, 150, |_| (r, true, Request::None));
    assert_eq!(
        (e[0].1, e[0].2, e[0].3),
        (S::Idle, S::Engaging, Cause::EngageRequest)
    );
    assert_eq!(
        (e[1].1, e[1].2, e[1].3),
        (S::Engaging, S::Engaged, Cause::Ramped)
    );
    assert!((e[1].0 - 1.0).abs() < 0.015, "{}", e[1].0);
    // engaged -> washing-out on request -> parked at rest; no re-engaging on request until
    // parked
    let e = run(&mut sup, &mut w, &mut x, 1500, |k| {
        (
            r,
            false,
            if k == 0 {
                Request::Washout
            } else {
                Request::None
            },
        )
    });
    assert_eq!(
        (e[0].1, e[0].2, e[0].3),
        (S::Engaged, S::WashingOut, Cause::WashoutRequest)
    );
    assert_eq!(
        (e[1].1, e[1].2, e[1].3),
        (S::WashingOut, S::Parked, Cause::AtRest)
    );
    // parked -> engaging on request
    let e = run(&mut sup, &mut w, &mut x, 120, |k| {
        (
            r,
            true,
            if k == 0 {
                Request::Engage
            } else {
                Request::None
            },
        )
    });
    assert_eq!(
        (e[0].1, e[0].2, e[0].3),
        (S::Parked, S::Engaging, Cause::EngageRequest)
    );
    // stale input -> washing-out; the input back within resume_s, continuous: engaged again
    let e = run(&mut sup, &mut w, &mut x, 30, |_| (r, false, Request::None));
    assert_eq!(e.last().unwrap().3, Cause::StaleInput);
    assert_eq!(sup.state(), S::WashingOut);
    let e = run(&mut sup, &mut w, &mut x, 5, |_| (r, true, Request::None));
    assert_eq!(
        (e[0].1, e[0].2, e[0].3),
        (S::WashingOut, S::Engaged, Cause::Resumed)
    );
    // stale for longer than resume_s: washing-out to rest
    let e = run(&mut sup, &mut w, &mut x, 1500, |_| {
        (r, false, Request::None)
    });
    assert_eq!(e[0].3, Cause::StaleInput);
    assert_eq!(sup.state(), S::Parked);
    // at rest, then valid fresh input for 2 s: parked -> engaging (re-engage)
    let e = run(&mut sup, &mut w, &mut x, 3000, |_| (r, true, Request::None));
    assert!(e
        .iter()
        .any(|e| e.1 == S::Parked && e.2 == S::Engaging && e.3 == Cause::Reengage));
    // invalid input for longer than 0.1 s -> washing-out
    let nan = mca_model::planar(f64::NAN, 0.0);
    let e = run(&mut sup, &mut w, &mut x, 30, |_| (nan, true, Request::None));
    assert_eq!(e.last().unwrap().3, Cause::InvalidInput);
    // too many fallbacks -> washing-out
    let mut sup = Supervisor::new(&CueingConfig::default(), 50).unwrap();
    let mut bad = Scripted::new(StepStatus::Infeasible, Input::zeros());
    let mut x = State::zeros();
    let e = run(&mut sup, &mut bad, &mut x, 60, |_| (r, true, Request::None));
    assert_eq!(
        (e[0].1, e[0].2, e[0].3),
        (S::Engaged, S::WashingOut, Cause::Fallbacks)
    );
    assert!((e[0].0 - 0.49).abs() < 0.015, "{}", e[0].0);
    // a state outside the limits (a disturbance) -> washing-out
    let mut sup = Supervisor::new(&CueingConfig::default(), 50).unwrap();
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.6;
    let mut u = Input::zeros();
    let (_, rep) = sup.step(&mut w, &x, &[r], true, Request::None, &mut u);
    assert_eq!(rep.transition.unwrap().cause, Cause::StateOutside);
    assert_eq!(rep.rung, Rung::Brake);
    // a non-finite state -> fault, latched: the braking law on the prediction
    let mut sup = Supervisor::new(&CueingConfig::default(), 50).unwrap();
    let mut x = moving();
    x[ix::V_LONG] = f64::NAN;
    let (_, rep) = sup.step(&mut w, &x, &[r], true, Request::None, &mut u);
    assert_eq!(rep.state, S::Fault);
    assert_eq!(rep.transition.unwrap().cause, Cause::NonFiniteState);
    assert!(u.iter().all(|v| v.is_finite()));
    let (_, rep) = sup.step(&mut w, &State::zeros(), &[r], true, Request::Engage, &mut u);
    assert_eq!(rep.state, S::Fault, "a fault latches");
    sup.reset();
    assert_eq!(sup.state(), S::Engaged);
}

#[test]
fn engaging_resets_the_controller_and_ramps_the_reference() {
    let mut cfg = cfg();
    cfg.supervisor.start_engaged = false;
    let mut sup = Supervisor::new(&cfg, 50).unwrap();
    let mut c = Scripted::new(StepStatus::Converged, Input::zeros());
    let mut u = Input::zeros();
    sup.step(
        &mut c,
        &State::zeros(),
        &[mca_model::planar(1.0, 1.0)],
        true,
        Request::None,
        &mut u,
    );
    assert_eq!(c.resets, 1);
    assert_eq!(sup.state(), SupervisorState::Engaging);
}

/// The guard's yaw-rate channel: in 6-DoF clipped at `guard.max_yaw_rate_deg_s` and its jumps
/// limited to `max_yaw_accel_deg_s2` a second, the vertical force like the planar ones; in
/// 4-DoF the channels not cued are 0 whatever was sent (a non-finite one too).
#[test]
fn guard_bounds_the_yaw_rate_and_zeroes_what_is_not_cued() {
    let cfg = cfg();
    let mut four = InputGuard::new(&cfg.guard, 0.01);
    let (v, f) = four.filter(&Output::new(0.5, 0.1, 3.0, f64::NAN));
    assert_eq!(v, mca_model::planar(0.5, 0.1));
    assert_eq!(f, Default::default());
    let mut six = InputGuard::new(&cfg.guard, 0.01).with_dof(mca_model::Dof::Six);
    let max = cfg.guard.max_yaw_rate_deg_s.to_radians();
    let (v, f) = six.filter(&Output::new(0.0, 0.0, 1.0, 10.0));
    assert_eq!((v[2], v[3]), (1.0, max));
    assert!(f.clipped && !f.rate_limited);
    // a jump of the yaw rate from the clip to 0 is limited to 36 deg/s in a 10 ms step
    let (v, f) = six.filter(&Output::new(0.0, 0.0, 1.0, 0.0));
    let step = cfg.guard.max_yaw_accel_deg_s2.to_radians() * 0.01;
    assert!((v[3] - (max - step)).abs() < 1e-12 && f.rate_limited);
    // the vertical force's jumps are the planar channels' bound
    let (v, f) = six.filter(&Output::new(0.0, 0.0, 50.0, v[3]));
    assert!((v[2] - (1.0 + cfg.guard.max_rate_mps3 * 0.01)).abs() < 1e-12 && f.rate_limited);
}

#[test]
fn guard_replaces_clips_and_limits() {
    let cfg = cfg();
    let mut g = InputGuard::new(&cfg.guard, 0.01);
    let (v, f) = g.filter(&mca_model::planar(1.0, -1.0));
    assert_eq!(v, mca_model::planar(1.0, -1.0));
    assert_eq!(f, Default::default());
    // a NaN: held for 50 ms, then decays to zero (time constant 0.2 s)
    for _ in 0..5 {
        let (v, f) = g.filter(&mca_model::planar(f64::NAN, 0.0));
        assert!(f.replaced);
        assert_eq!(v, mca_model::planar(1.0, -1.0));
    }
    let mut last = 1.0;
    for _ in 0..200 {
        let (v, _) = g.filter(&mca_model::planar(f64::NAN, f64::NAN));
        assert!(v[0] < last && v[0] > 0.0);
        last = v[0];
    }
    assert!(last < 1e-3);
    // a spike: clipped to 2 g and its jump limited to 500 m/s^3 (5 m/s^2 a step)
    let mut g = InputGuard::new(&cfg.guard, 0.01);
    g.filter(&Output::zeros());
    let (v, f) = g.filter(&mca_model::planar(1e30, -1e30));
    assert!(f.clipped && f.rate_limited);
    assert_eq!(v, mca_model::planar(5.0, -5.0));
    let (v, _) = g.filter(&mca_model::planar(1e30, -1e30));
    assert_eq!(v, mca_model::planar(10.0, -10.0));
    for _ in 0..5 {
        g.filter(&mca_model::planar(1e30, -1e30));
    }
    let (v, _) = g.filter(&mca_model::planar(1e30, -1e30));
    assert!((v[0] - 19.62).abs() < 1e-12);
    // the paper's steps (2 m/s^2 in one step) pass untouched
    let mut g = InputGuard::new(&cfg.guard, 0.01);
    g.filter(&Output::zeros());
    let (v, f) = g.filter(&mca_model::planar(2.0, 2.0));
    assert_eq!((v, f), (mca_model::planar(2.0, 2.0), Default::default()));
    // the optional low-pass: a first-order filter
    let mut c2 = cfg.clone();
    c2.guard.lowpass_hz = 1.0;
    let mut g = InputGuard::new(&c2.guard, 0.01);
    let (v, _) = g.filter(&mca_model::planar(1.0, 1.0));
    let k = 1.0 - (-2.0 * std::f64::consts::PI * 0.01f64).exp();
    assert!((v[0] - k).abs() < 1e-12);
}

fn nmpc(cfg: &CueingConfig, mode: Mode, budget: Option<Duration>) -> NmpcController {
    let settings = NmpcSettings {
        mode,
        time_budget: budget,
        ..NmpcSettings::from_config(&cfg.nmpc)
    };
    <NmpcController>::new(cfg, settings, WarmStart::Shift).unwrap()
}

/// The first case, made deterministic: a zero time budget (every solve ends `deadline`
/// before its first QP; a 1 ms budget did so on most steps) used to freeze the command and throw
/// the platform 2.5 m out in sqp mode.
#[test]
fn zero_budget_keeps_the_platform_inside() {
    let cfg = cfg();
    let model = PlatformModel::new(&cfg.model);
    let r = mca_scenarios::Scenario::MultiEvent { duration_s: 20.0 }
        .reference(0.01)
        .unwrap();
    for mode in [Mode::Sqp, Mode::Rti] {
        let mut c = nmpc(&cfg, mode, Some(Duration::ZERO));
        let mut sup = Supervisor::new(&cfg, 50).unwrap();
        let mut x = State::zeros();
        let mut u = Input::zeros();
        for k in 0..r.len() {
            let end = (k + 51).min(r.len());
            sup.step(&mut c, &x, &r.samples[k..end], true, Request::None, &mut u);
            assert_safe(&cfg, &x, &u);
            x = model.step(&x, &u);
        }
    }
}

/// The rule's rollout (chain by chain, squared radii, the tilt's cruise skipped) gives the verdict
/// of a plain rollout of the braking law on the 12-state model with the full constraint set.
#[test]
fn the_fast_rollout_agrees_with_a_plain_one() {
    let cfg = cfg();
    let rule = SafetyRule::new(&cfg).unwrap();
    let law = rule.law();
    let model = PlatformModel::new(&cfg.model);
    let cons = Constraints::new(&cfg.model);
    let plain = |x0: &State| -> bool {
        let mut x = *x0;
        let mut u = Input::zeros();
        for _ in 0..3000 {
            if law.at_rest(&x) {
                return true;
            }
            law.command(&x, &mut u);
            x = model.step(&x, &u);
            if cons.max_state_violation(&x).0 > cfg.supervisor.tolerance {
                return false;
            }
        }
        false
    };
    let (mut agree, mut ok) = (0, 0);
    for seed in 0..400u64 {
        let h = |i: u64| ((seed * 6007 + i * 7_368_787) % 10_007) as f64 / 5003.5 - 1.0;
        let mut x = State::zeros();
        x[ix::S_LONG] = 0.3 * h(1);
        x[ix::S_LAT] = 0.3 * h(2);
        x[ix::V_LONG] = 0.1 * h(3);
        x[ix::V_LAT] = 0.1 * h(4);
        x[ix::THETA_LONG] = 0.5 * h(5);
        x[ix::THETA_LAT] = 0.5 * h(6);
        x[ix::OMEGA_LONG] = 0.05 * h(7);
        x[ix::OMEGA_LAT] = 0.045 * h(8);
        x[ix::A_LONG_TRAN] = 0.2 * h(9);
        x[ix::A_LAT_TRAN] = 0.2 * h(10);
        x[ix::A_LONG_ROT] = 0.5 * h(11);
        x[ix::A_LAT_ROT] = 0.5 * h(12);
        let fast = rule.way_to_stop(&x).is_ok();
        assert_eq!(fast, plain(&x), "seed {seed}: {x:?}");
        agree += 1;
        ok += usize::from(fast);
    }
    // both verdicts occur
    assert!(ok > 20 && ok < agree - 20, "{ok} of {agree}");
}

#[test]
fn with_leg_limits_the_rule_holds_the_legs_and_the_law_keeps_them_to_rest() {
    let mut cfg = cfg();
    cfg.nmpc.leg_limits = true;
    let rule = SafetyRule::new(&cfg).unwrap();
    let without = SafetyRule::new(&CueingConfig::default()).unwrap();
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod).unwrap();
    let model = PlatformModel::new(&cfg.model);
    // 0.45 m of surge with 10 deg of pitch: inside the MCA's limits, outside the hexapod's
    let mut x = State::zeros();
    x[ix::S_LONG] = 0.45;
    x[ix::THETA_LONG] = 10f64.to_radians();
    assert!(!hex.in_stroke(&hex.legs(&hex.mca_pose(&x))));
    assert!(without.inside(&x) && !rule.inside(&x));
    assert!(rule.leg_excess(&x) > 0.01 && without.leg_excess(&x) == 0.0);
    // a command that holds it there is refused for the legs, and only for them
    assert!(matches!(
        rule.check(&x, &Input::zeros()),
        Err(mca_cueing::supervisor::Refusal::Leg(e)) if e > 0.01
    ));
    assert!(without.check(&x, &Input::zeros()).is_ok());
    // from a certified state (inside, its way to stop kept, legs included) the law's commands
    // stay admissible, legs included, until rest
    let law = rule.law();
    let mut certified = 0;
    for seed in 0..300u64 {
        if certified == 40 {
            break;
        }
        let h = |i: u64| ((seed * 7919 + i * 104_729) % 1000) as f64 / 500.0 - 1.0;
        let mut x = State::zeros();
        x[ix::S_LONG] = 0.3 * h(1);
        x[ix::S_LAT] = 0.3 * h(2);
        x[ix::V_LONG] = 0.1 * h(3);
        x[ix::V_LAT] = 0.1 * h(4);
        x[ix::THETA_LONG] = 0.2 * h(5);
        x[ix::THETA_LAT] = 0.2 * h(6);
        x[ix::OMEGA_LONG] = 0.04 * h(7);
        x[ix::OMEGA_LAT] = 0.03 * h(8);
        // certified: the zero-acceleration state's next step is admissible from here
        let mut u = Input::zeros();
        law.command(&x, &mut u);
        let prev = x;
        if !(rule.inside(&x) && rule.check(&prev, &u).is_ok()) {
            continue;
        }
        x = model.step(&x, &u);
        certified += 1;
        let mut k = 0;
        while !law.at_rest(&x) {
            law.command(&x, &mut u);
            assert!(rule.check(&x, &u).is_ok(), "seed {seed}, step {k}");
            x = model.step(&x, &u);
            assert!(
                hex.in_stroke(&hex.legs(&hex.mca_pose(&x))),
                "seed {seed}, step {k}"
            );
            k += 1;
            assert!(k < 3000, "seed {seed}: no rest in 30 s");
        }
    }
    assert_eq!(certified, 40);
}

#[test]
fn the_leg_rollout_that_skips_leg_checks_agrees_with_one_that_checks_every_step() {
    // 6-DoF with the legs: the rule computes the legs only where its bound says one may have
    // left the stroke; a plain rollout computes them at every step
    let mut cfg = cfg();
    cfg.model.platform.dof = 6;
    cfg.nmpc.leg_limits = true;
    let rule = SafetyRule::new(&cfg).unwrap();
    let hex = mca_hexapod::Hexapod::new(&cfg.hexapod).unwrap();
    let law = rule.law();
    let model = PlatformModel::new(&cfg.model);
    let tol = cfg.supervisor.tolerance;
    let max_steps = (cfg.supervisor.stop_horizon_s / cfg.model.platform.ts_s).ceil() as usize;
    let plain = |x0: &State| -> Result<(), usize> {
        let mut x = *x0;
        let mut u = Input::zeros();
        let mut k = 0;
        while !law.at_rest(&x) {
            if k >= max_steps {
                return Err(k);
            }
            law.command(&x, &mut u);
            x = model.step(&x, &u);
            k += 1;
            // a NaN excess is a refusal too
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(hex.state_leg_excess(&x) <= tol) {
                return Err(k);
            }
        }
        Ok(())
    };
    let (mut ok, mut refused, mut late) = (0, 0, 0);
    for seed in 0..600u64 {
        let h = |i: u64| ((seed * 6007 + i * 7_368_787) % 10_007) as f64 / 5003.5 - 1.0;
        let mut x = State::zeros();
        x[ix::S_LONG] = 0.2 * h(1);
        x[ix::S_LAT] = 0.2 * h(2);
        x[ix::V_LONG] = 0.8 * h(3);
        x[ix::V_LAT] = 0.8 * h(4);
        x[ix::THETA_LONG] = 0.1 * h(5);
        x[ix::THETA_LAT] = 0.1 * h(6);
        x[ix::OMEGA_LONG] = 0.05 * h(7);
        x[ix::OMEGA_LAT] = 0.045 * h(8);
        x[ix::S_VERT] = 0.2 * h(9);
        x[ix::V_VERT] = 0.3 * h(10);
        x[ix::PSI] = 0.3 * h(11);
        x[ix::OMEGA_YAW] = 0.3 * h(12);
        let fast = rule.legs_on_the_way_to_stop(&x);
        let slow = plain(&x);
        match (fast, slow) {
            (Ok(()), Ok(())) => ok += 1,
            (Err(mca_cueing::supervisor::Refusal::NoWayToStop(a)), Err(b)) if a == b => {
                refused += 1;
                late += usize::from(a > 1);
            }
            (f, s) => panic!("seed {seed}: {f:?} against {s:?} from {x:?}"),
        }
    }
    // both verdicts occur, and refusals after the first step (where the skips matter)
    assert!(
        ok > 50 && refused > 50 && late > 20,
        "{ok} {refused} {late}"
    );
}

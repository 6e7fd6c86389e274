//! The supervisor's freshness rules on the streams a real network delivers: random loss, loss in
//! bursts, a dead stream, a thin one, a drop-out and its resume, and the re-engage time after a
//! washout for too many fallbacks. Every command sent is checked against the limits.

use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::{Cause, Request, Supervisor, SupervisorState as S};
use mca_cueing::washout::ClassicalWashout;
use mca_cueing::{Controller, StepReport, StepStatus};
use mca_model::{Constraints, Input, Output, PlatformModel, State};

/// A small deterministic generator (xorshift), so that every loss pattern is reproducible.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

struct Run {
    cfg: CueingConfig,
    sup: Supervisor,
    ctrl: Box<dyn Controller>,
    x: State,
    k: usize,
    /// (step, from, to, cause) of every transition, earlier ones of a step first.
    events: Vec<(usize, S, S, Cause)>,
    engaged_steps: usize,
}

impl Run {
    /// Parked at rest, as `mca serve` starts its supervisor.
    fn parked(cfg: CueingConfig) -> Self {
        let mut sup = Supervisor::new(&cfg, 50).unwrap();
        sup.park();
        Self {
            ctrl: Box::new(ClassicalWashout::new(&cfg)),
            cfg,
            sup,
            x: State::zeros(),
            k: 0,
            events: Vec::new(),
            engaged_steps: 0,
        }
    }

    fn step(&mut self, r: Output, fresh: bool) {
        let model = PlatformModel::new(&self.cfg.model);
        let cons = Constraints::new(&self.cfg.model);
        let mut u = Input::zeros();
        let (_, rep) = self.sup.step(
            self.ctrl.as_mut(),
            &self.x,
            &[r],
            fresh,
            Request::None,
            &mut u,
        );
        for t in rep.earlier.into_iter().chain([rep.transition]).flatten() {
            self.events.push((self.k, t.from, t.to, t.cause));
        }
        assert!(u.iter().all(|v| v.is_finite()));
        assert_eq!(cons.max_input_violation(&u), 0.0);
        self.x = model.step(&self.x, &u);
        let (v, c) = cons.max_state_violation(&self.x);
        assert!(v <= self.cfg.supervisor.tolerance, "{} by {v}", c.name());
        if rep.state == S::Engaged {
            self.engaged_steps += 1;
        }
        self.k += 1;
    }

    fn first(&self, to: S) -> Option<usize> {
        self.events.iter().find(|e| e.2 == to).map(|e| e.0)
    }

    fn count(&self, cause: Cause) -> usize {
        self.events.iter().filter(|e| e.3 == cause).count()
    }
}

fn sine(k: usize) -> Output {
    let t = k as f64 * 0.01;
    mca_model::planar(0.8 * (0.5 * t).sin(), 0.6 * (0.3 * t).sin())
}

/// Fresh on each step with probability `1 - loss`.
fn lossy(loss: f64, seed: u64, steps: usize) -> Run {
    let mut run = Run::parked(CueingConfig::default());
    let mut rng = Rng(seed);
    for k in 0..steps {
        let fresh = rng.uniform() >= loss;
        run.step(sine(k), fresh);
    }
    run
}

#[test]
fn a_lossy_stream_engages_after_reengage_s_and_stays_engaged() {
    let reengage = 200; // 2 s of 10 ms steps
    for (loss, seed) in [(0.05, 1), (0.1, 2), (0.2, 3), (0.4, 4)] {
        let run = lossy(loss, seed, 6000);
        let engaging = run.first(S::Engaging).expect("engages");
        assert!(
            engaging <= reengage + 5,
            "{loss}: engaging at step {engaging}"
        );
        // random loss this thin never makes 11 stale steps in a row at these rates often
        let washouts = run.count(Cause::StaleInput) + run.count(Cause::SparseInput);
        assert!(
            washouts <= 2,
            "{loss}: {washouts} washouts {:?}",
            run.events
        );
        let share = run.engaged_steps as f64 / 6000.0;
        assert!(share > 0.9, "{loss}: engaged {share}");
    }
}

#[test]
fn a_dead_stream_washes_out_within_stale_s_and_a_step() {
    let mut run = lossy(0.2, 7, 3000);
    assert_eq!(run.sup.state(), S::Engaged);
    let last_fresh = run.k;
    run.step(sine(last_fresh), true);
    for k in 0..30 {
        run.step(sine(last_fresh + k), false);
    }
    let (k, _, to, cause) = *run.events.last().unwrap();
    assert_eq!((to, cause), (S::WashingOut, Cause::StaleInput));
    // stale_s = 0.1 s: the 11th stale step in a row
    assert!(
        k - last_fresh <= 11,
        "washed out {} steps after",
        k - last_fresh
    );
}

#[test]
fn a_thin_stream_washes_out_and_does_not_engage() {
    // one fresh step in five: never 11 stale in a row, but a share of 0.2 at most
    let mut run = lossy(0.0, 1, 400);
    assert_eq!(run.sup.state(), S::Engaged);
    for k in 0..3000 {
        run.step(sine(400 + k), k % 6 == 0);
    }
    assert!(run.count(Cause::SparseInput) >= 1, "{:?}", run.events);
    assert_ne!(run.sup.state(), S::Engaged);
    assert_eq!(run.count(Cause::Reengage), 1, "only the first engage");
}

#[test]
fn burst_loss_resumes_without_parking() {
    // 150 ms bursts, about 1% of the steps starting one (6% of the samples lost)
    let mut run = lossy(0.0, 1, 400);
    let mut rng = Rng(11);
    let mut burst = 0usize;
    for k in 0..15_000 {
        if burst == 0 && rng.uniform() < 0.004 {
            burst = 15;
        }
        let fresh = burst == 0;
        burst = burst.saturating_sub(1);
        run.step(sine(400 + k), fresh);
    }
    let washouts = run.count(Cause::StaleInput);
    let resumed = run.count(Cause::Resumed);
    assert!(washouts >= 20, "bursts seen: {washouts}");
    assert_eq!(resumed, washouts, "{:?}", run.events);
    assert_eq!(run.count(Cause::AtRest), 0, "never parked");
    let share = run.engaged_steps as f64 / run.k as f64;
    assert!(share > 0.9, "engaged {share}");
}

#[test]
fn a_jump_across_the_drop_out_does_not_resume() {
    let mut run = lossy(0.0, 1, 400);
    for k in 0..20 {
        run.step(sine(400 + k), false);
    }
    assert_eq!(run.sup.state(), S::WashingOut);
    // the reference comes back 3 m/s^2 away: no resume, the washout goes on to rest
    for _ in 0..4000 {
        run.step(mca_model::planar(3.0, 0.0), true);
    }
    assert_eq!(run.count(Cause::Resumed), 0, "{:?}", run.events);
    assert!(
        run.count(Cause::AtRest) >= 1 && run.count(Cause::Reengage) >= 2,
        "{:?}",
        run.events
    );
}

/// A controller whose every solve fails.
struct Failing;

impl Controller for Failing {
    fn name(&self) -> &'static str {
        "failing"
    }
    fn step(&mut self, _x: &State, _r: &[Output], u: &mut Input) -> StepReport {
        *u = Input::zeros();
        StepReport::simple(StepStatus::Infeasible, false)
    }
    fn reset(&mut self) {}
}

#[test]
fn after_too_many_fallbacks_it_reengages_reengage_s_after_parking() {
    let mut run = Run::parked(CueingConfig::default());
    run.ctrl = Box::new(Failing);
    for k in 0..1500 {
        run.step(sine(k), true);
    }
    let parked: Vec<usize> = run
        .events
        .iter()
        .filter(|e| e.2 == S::Parked)
        .map(|e| e.0)
        .collect();
    let reengaged: Vec<usize> = run
        .events
        .iter()
        .filter(|e| e.3 == Cause::Reengage)
        .map(|e| e.0)
        .collect();
    assert!(run.count(Cause::Fallbacks) >= 2, "{:?}", run.events);
    for p in &parked {
        let next = reengaged.iter().find(|r| *r > p).copied();
        if let Some(r) = next {
            assert!(r - p >= 200, "re-engaged {} steps after parking", r - p);
        }
    }
}

#[test]
fn two_transitions_in_one_step_are_both_reported() {
    // engaged on a state outside the limits with a washout request: the request's transition
    // and the state's (washing-out, then ... at rest) come in one step's report
    let cfg = CueingConfig::default();
    let mut sup = Supervisor::new(&cfg, 50).unwrap();
    let mut w = ClassicalWashout::new(&cfg);
    let mut u = Input::zeros();
    // parked at rest with an engage request and a stale input: engaging, then washed out for
    // stale input in the same step
    sup.park();
    let x = State::zeros();
    for _ in 0..20 {
        let (_, rep) = sup.step(&mut w, &x, &[Output::zeros()], false, Request::None, &mut u);
        assert!(
            rep.transition.is_none(),
            "parked stays parked on stale input"
        );
    }
    let (_, rep) = sup.step(
        &mut w,
        &x,
        &[Output::zeros()],
        false,
        Request::Engage,
        &mut u,
    );
    let all: Vec<_> = rep
        .earlier
        .into_iter()
        .chain([rep.transition])
        .flatten()
        .map(|t| (t.from, t.to, t.cause))
        .collect();
    assert_eq!(
        all,
        [
            (S::Parked, S::Engaging, Cause::EngageRequest),
            (S::Engaging, S::WashingOut, Cause::StaleInput)
        ]
    );
}

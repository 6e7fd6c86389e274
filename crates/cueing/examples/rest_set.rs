//! Prints the supervisor's rest set and times the stop check at a few states.
use mca_cueing::config::CueingConfig;
use mca_cueing::supervisor::SafetyRule;
use mca_model::{ix, Input, State};
fn main() {
    let cfg = CueingConfig::default();
    let rule = SafetyRule::new(&cfg).expect("rule");
    println!("rest set {:?}", rule.law().rest_set());
    let mut x = State::zeros();
    x[ix::THETA_LONG] = 0.3;
    x[ix::S_LAT] = 0.3;
    x[ix::V_LAT] = 0.05;
    let t = std::time::Instant::now();
    let n = 1000;
    let mut ok = 0;
    for _ in 0..n {
        ok += rule.check(&x, &Input::zeros()).is_ok() as usize;
    }
    println!(
        "check {:.1} us ({ok} ok)",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}

//! `mca soak`: random faults of every kind on random references, on a virtual clock.

use mca_sim::faults::FAULT_KINDS;
use mca_sim::soak::{soak, SoakSettings};

use crate::args::RunArgs;
use crate::common::{load_config, make_controller, progress, CliResult};

/// The longest soak, hours (the random reference is held: 5.8 MB an hour).
pub const MAX_HOURS: f64 = 100.0;

/// Runs the soak and prints its figures; fails (exit 1) when a limit was broken beyond the
/// tolerance or a command was not finite.
pub fn command(hours: f64, seed: u64, fault_every_s: f64, args: &RunArgs) -> CliResult<()> {
    if !(hours.is_finite() && hours > 0.0 && hours <= MAX_HOURS) {
        return Err(format!("--hours {hours}: must be positive and at most {MAX_HOURS}").into());
    }
    if !(fault_every_s.is_finite() && fault_every_s >= 0.1) {
        return Err(format!("--fault-every {fault_every_s}: must be at least 0.1 s").into());
    }
    if args.plant != mca_sim::runner::Plant::Model {
        return Err(format!(
            "--plant {}: the soak runs on the model plant only (its virtual clock steps the \
             12-state model); mca run --plant emulator runs one scenario on the legs' servos",
            args.plant.as_str()
        )
        .into());
    }
    let cfg = load_config(args.config.as_deref())?;
    let mut controller = make_controller(&args.ctl, &cfg)?;
    let duration_s = hours * 3600.0;
    let steps = (duration_s / cfg.platform.ts_s) as usize + 1;
    let pb = progress(steps, "soak", "steps");
    let settings = SoakSettings {
        duration_s,
        seed,
        fault_every_s,
    };
    let r = soak(&cfg, controller.as_mut(), &settings, |k| {
        if k % 256 == 0 {
            pb.set_position(k as u64)
        }
    })?;
    pb.finish_and_clear();
    let s = &r.safety;
    println!(
        "soak {} h of {} ({}{}), seed {seed}: {} steps in {:.1} s wall ({:.1}x real time)",
        hours,
        controller.name(),
        controller.mode().map_or("-", |m| m.as_str()),
        controller
            .strategy()
            .map(|s| format!(", {s}"))
            .unwrap_or_default(),
        s.steps,
        r.wall_s,
        duration_s / r.wall_s.max(1e-9)
    );
    let faults: Vec<String> = FAULT_KINDS
        .iter()
        .zip(r.faults)
        .map(|(k, n)| format!("{k} {n}"))
        .collect();
    println!(
        "  faults injected {} ({})",
        r.faults.iter().sum::<u64>(),
        faults.join(", ")
    );
    println!(
        "  commands: {}   not admissible {}",
        per_rung(&s.rungs.map(|n| n.to_string())),
        s.inadmissible
    );
    let d = &r.driving_rungs;
    println!(
        "  while the controller drives (engaging, engaged): {}",
        per_rung(&d.map(|n| n.to_string()))
    );
    let rmse: Vec<String> = r
        .rung_rmse
        .iter()
        .map(|v| v.map_or("-".to_owned(), |v| format!("{v:.3}")))
        .collect();
    println!(
        "  RMSE of the felt force while engaged, per rung (m/s^2): {}",
        per_rung(&rmse)
    );
    println!(
        "  supervisor: {} transitions, {} fault resets; steps engaged {} engaging {} washing-out {} parked {}",
        r.transitions, r.resets, r.states[2], r.states[1], r.states[3], r.states[4]
    );
    println!(
        "  step time p50 {:.1} us  p99 {:.1} us  max {:.1} us",
        r.step_us[0], r.step_us[1], r.step_us[2]
    );
    println!(
        "  non-finite commands {}   largest input-bound violation {:.3e}   steps with the state outside after a disturbance {}",
        s.non_finite_commands, s.max_input_violation, s.steps_outside
    );
    println!(
        "  per limit (tolerance {:e}): largest violation / smallest margin of the commanded next states",
        cfg.supervisor.tolerance
    );
    for (i, c) in mca_model::Constraints::new(&cfg.model())
        .all()
        .iter()
        .enumerate()
    {
        println!(
            "    {:<22} {:>10.3e} / {:>10.3e} {}",
            c.name(),
            s.max_violation[i],
            s.min_margin[i],
            c.unit()
        );
    }
    if s.counts_legs() {
        println!(
            "    {:<22} {:>10.3e} / {:>10.3e} m",
            "leg stroke", s.max_leg_violation, s.min_leg_margin
        );
    }
    if s.primary_never() {
        return Err(format!(
            "{} was never the primary command over the soak: every step fell back",
            controller.name()
        )
        .into());
    }
    if s.held() {
        println!("  every limit held to the tolerance");
        Ok(())
    } else {
        let (v, c) = s.worst();
        if s.max_leg_violation > v || s.max_leg_violation.is_nan() {
            return Err(format!(
                "a limit was broken: a leg beyond its stroke by {:.3e} m",
                s.max_leg_violation
            )
            .into());
        }
        Err(format!(
            "a limit was broken: {} by {v:.3e} {} (or a command was not finite or out of bounds)",
            c.name(),
            c.unit()
        )
        .into())
    }
}

/// `name value` per rung in the chain's order, of values in the order of `Rung::index`.
fn per_rung(v: &[String]) -> String {
    mca_cueing::supervisor::Rung::CHAIN
        .iter()
        .map(|r| format!("{} {}", r.as_str(), v[r.index()]))
        .collect::<Vec<_>>()
        .join("  ")
}

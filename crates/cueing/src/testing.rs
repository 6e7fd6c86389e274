//! Controllers that stand for a failing solver: for tests, and to show the fallback chain at
//! work.

use mca_model::{Input, Output, State};

use crate::{Controller, StepReport, StepStatus};

/// A controller whose every solve fails (`infeasible`, with no command of its own): the
/// supervisor's chain sends every step.
#[derive(Clone, Copy, Debug, Default)]
pub struct NeverSolves;

impl Controller for NeverSolves {
    fn name(&self) -> &'static str {
        "never-solves"
    }

    fn step(&mut self, _x: &State, _reference: &[Output], u: &mut Input) -> StepReport {
        *u = Input::zeros();
        StepReport::simple(StepStatus::Infeasible, false)
    }

    fn reset(&mut self) {}
}

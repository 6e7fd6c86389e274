//! The hybrid controller of the paper: the implicit NMPC warm-started by the explicit MPC's
//! look-up table.
//!
//! Each step the parameter `[x0[0..8], r_long, r_lat]` is located in the table; the `hybrid-*`
//! strategies build the NMPC's guess from the explicit inputs (`hybrid-first`: the first held
//! over the horizon; `hybrid-all`: each held for `Ts_e / Ts` steps), and a miss falls back to
//! `hold-first` for that step (counted in the report). With any strategy the table's law is the
//! supervisor's [`Rung::Table`] fallback where the parameter is inside the table.

use crate::config::CueingConfig;
use mca_implicit::{AsAnySolver, NmpcSettings, NmpcSolver};
use mca_model::{ix, Constraints, Input, Output, State, NU4};

/// The parameters of a 6-DoF table: 12 states and 4 references.
const SIX_PARAMS: usize = 16;
use mca_table::{Lookup, Table};

use crate::nmpc::{ControllerError, NmpcController, WarmStart};
use crate::supervisor::Rung;
use crate::{Controller, StepReport};

/// The most explicit steps whose inputs a `hybrid-all` guess reads (a longer explicit horizon
/// holds its 16th input), so that the guess is built on the stack.
const MAX_EXPLICIT_STEPS: usize = 16;

/// The NMPC with the explicit table.
#[derive(Clone, Debug)]
pub struct HybridController<
    const NX: usize = { mca_model::NX4 },
    const NU: usize = { mca_model::NU4 },
    const NZ: usize = { mca_model::NX4 + mca_model::NU4 },
> {
    nmpc: NmpcController<NX, NU, NZ>,
    table: Table,
    /// Steps of `Ts` per explicit step `Ts_e`.
    hold_steps: usize,
    param: Vec<f64>,
    explicit_u: Vec<f64>,
    /// Whether this step's parameter was inside the table.
    inside: bool,
    /// The platform's limits, to clamp the table's command.
    constraints: Constraints,
    /// The last step's reference (`hybrid-shift` compares the new one with it).
    last_reference: Option<Output>,
    /// `explicit.shift_jump_mps2`.
    jump: f64,
}

/// The 6-DoF hybrid controller.
pub type HybridController6 = HybridController<{ mca_model::NX }, { mca_model::NU }, 24>;

impl<const NX: usize, const NU: usize, const NZ: usize> HybridController<NX, NU, NZ>
where
    NmpcSolver<NX, NU, NZ>: AsAnySolver,
{
    /// The hybrid controller of a configuration with its table (any strategy; the `hybrid-*`
    /// ones read the table for their guess, every one uses it for its fallback).
    pub fn new(
        cfg: &CueingConfig,
        settings: NmpcSettings,
        strategy: WarmStart,
        table: Table,
    ) -> Result<Self, ControllerError> {
        let dof = cfg.model.dof();
        let want = match dof {
            mca_model::Dof::Four => 10,
            mca_model::Dof::Six => SIX_PARAMS,
        };
        if table.n_p != want {
            return Err(ControllerError::TableDof {
                dof: dof.number(),
                want,
                got: table.n_p,
            });
        }
        // only a converged solve's first input becomes the next `hold-first` guess
        let nmpc = NmpcController::<NX, NU, NZ>::with_any_strategy(cfg, settings, strategy, true)?;
        Ok(Self {
            nmpc,
            hold_steps: (cfg.explicit.ts_s / cfg.model.platform.ts_s)
                .round()
                .max(1.0) as usize,
            param: vec![0.0; table.n_p],
            explicit_u: vec![0.0; table.n_u],
            table,
            inside: false,
            constraints: Constraints::new(&cfg.model),
            last_reference: None,
            jump: cfg.explicit.shift_jump_mps2,
        })
    }

    /// The NMPC inside.
    pub fn nmpc(&self) -> &NmpcController<NX, NU, NZ> {
        &self.nmpc
    }

    /// Locates the step's parameter in the table; true when inside (its inputs are then in
    /// `explicit_u`).
    fn locate(&mut self, x: &State, r: &Output) -> bool {
        let t = &self.table;
        if self.param.len() == SIX_PARAMS {
            // the 6-DoF table's states: the paper's 8, then heave's and yaw's rate and position
            self.param[..8].copy_from_slice(&x.as_slice()[..8]);
            for (p, i) in
                self.param[8..12]
                    .iter_mut()
                    .zip([ix::V_VERT, ix::S_VERT, ix::OMEGA_YAW, ix::PSI])
            {
                *p = x[i];
            }
            self.param[12..16].copy_from_slice(r.as_slice());
        } else {
            let nx = t.n_p.saturating_sub(2).min(self.param.len()).min(8);
            for i in 0..nx {
                self.param[i] = x[i];
            }
            if self.param.len() >= nx + 2 {
                self.param[nx] = r[0];
                self.param[nx + 1] = r[1];
            }
        }
        matches!(
            t.evaluate(&self.param, &mut self.explicit_u),
            Lookup::Inside(_)
        )
    }

    /// The explicit law's input `k` of its horizon (the last one beyond it).
    pub fn explicit_input(&self, k: usize) -> Input {
        let mut u = Input::zeros();
        let nu = self.explicit_nu();
        let n = self.explicit_u.len() / nu;
        if n > 0 {
            let k = k.min(n - 1);
            for j in 0..nu {
                u[j] = self.explicit_u[k * nu + j];
            }
        }
        u
    }

    /// The inputs a step of the table's law has: the paper's 4, or 6 with heave and yaw.
    fn explicit_nu(&self) -> usize {
        if self.param.len() == SIX_PARAMS {
            mca_model::NU
        } else {
            NU4
        }
    }

    /// Locates `(x, r)` in the table and hands the strategy's guess to `then` (the table's
    /// inputs where the strategy reads them and the parameter is inside, else `None`: the
    /// NMPC's own guess); returns whether the parameter was inside and what `then` returned.
    fn with_guess<T>(
        &mut self,
        x: &State,
        r: &Output,
        then: impl FnOnce(&mut NmpcController<NX, NU, NZ>, Option<&dyn Fn(usize) -> Input>) -> T,
    ) -> (bool, T) {
        let inside = self.locate(x, r);
        let strategy = self.nmpc.warm_start();
        let jumped = match self.last_reference {
            Some(last) => (r - last).amax() > self.jump,
            None => true,
        };
        self.last_reference = Some(*r);
        // hybrid-shift reads the table only where the shifted plan is stale or missing
        let reads = strategy != WarmStart::HybridShift || jumped || !self.nmpc.has_previous();
        if strategy.uses_table() && inside && reads {
            let ne = (self.explicit_u.len() / self.explicit_nu()).clamp(1, MAX_EXPLICIT_STEPS);
            let mut inputs = [Input::zeros(); MAX_EXPLICIT_STEPS];
            for (k, v) in inputs.iter_mut().enumerate().take(ne) {
                *v = self.explicit_input(k);
            }
            let steps = self.hold_steps;
            let all = matches!(strategy, WarmStart::HybridAll | WarmStart::HybridShift);
            let f = move |k: usize| {
                if all {
                    inputs[(k / steps).min(ne - 1)]
                } else {
                    inputs[0]
                }
            };
            (inside, then(&mut self.nmpc, Some(&f)))
        } else {
            (inside, then(&mut self.nmpc, None))
        }
    }

    /// Locates `(x, r)` in the table and sets the strategy's guess (as a step would); returns
    /// whether the parameter was inside the table. For tests and inspection.
    pub fn guess_for(&mut self, x: &State, r: &Output) -> bool {
        self.with_guess(x, r, |nmpc, inputs| nmpc.set_guess_from(x, inputs))
            .0
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize> Controller for HybridController<NX, NU, NZ>
where
    NmpcSolver<NX, NU, NZ>: AsAnySolver,
{
    fn name(&self) -> &'static str {
        "hybrid"
    }

    fn strategy(&self) -> Option<WarmStart> {
        self.nmpc.strategy()
    }

    fn mode(&self) -> Option<mca_implicit::Mode> {
        self.nmpc.mode()
    }

    fn step(&mut self, x: &State, reference: &[Output], u: &mut Input) -> StepReport {
        self.inside = false;
        if !NmpcController::<NX, NU, NZ>::inputs_finite(x, reference) {
            // the NMPC refuses the step (its report says why); the table is not read
            return self.nmpc.step_from(x, reference, u, None);
        }
        let (inside, mut rep) = self.with_guess(x, &reference[0], |nmpc, inputs| {
            nmpc.step_from(x, reference, u, inputs)
        });
        self.inside = inside;
        rep.explicit_miss = !inside;
        rep
    }

    fn fallback(&mut self, rung: Rung, x: &State, u: &mut Input) -> bool {
        match rung {
            Rung::Table if self.inside => {
                *u = self.explicit_input(0);
                self.constraints.clamp_input(u);
                true
            }
            _ => self.nmpc.fallback(rung, x, u),
        }
    }

    fn nmpc_solver_mut(&mut self) -> Option<mca_implicit::AnySolverMut<'_>> {
        Some(self.nmpc.solver_mut().as_any_solver())
    }

    fn reset(&mut self) {
        self.nmpc.reset();
        self.inside = false;
        self.last_reference = None;
    }
}

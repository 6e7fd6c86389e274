//! What the supervisor's safe table is built from: one polytope per chain of the model (the
//! braking law's viable set's inner approximation, made by the supervisor), and the chain's
//! one step. Building the table is the offline crate's (`mca_explicit::safe`).

/// One chain's polytope `g' z <= h` over `z = (q, r, a)`, its state and input indices, and its
/// one step `z+ = A z + b u` under the model.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChainPolytope {
    /// The chain's position (a state index).
    pub q: usize,
    /// Its rate.
    pub r: usize,
    /// Its acceleration.
    pub a: usize,
    /// Its command (an input index).
    pub u: usize,
    /// Chains of one group have limits in common (the translations' circles): their commands
    /// come from one law, all from the table or all from the braking law.
    pub group: usize,
    /// The rows `(g, h)`: `g' z <= h`, `h > 0` (the neutral point is inside).
    pub rows: Vec<([f64; 3], f64)>,
    /// The chain's one step: `z+ = a_mat z + b u`.
    pub a_mat: [[f64; 3]; 3],
    /// Its input column.
    pub b: [f64; 3],
}

impl ChainPolytope {
    /// Whether `z` satisfies every row to `tol`.
    pub fn contains(&self, z: [f64; 3], tol: f64) -> bool {
        self.rows
            .iter()
            .all(|(g, h)| g[0] * z[0] + g[1] * z[1] + g[2] * z[2] <= h + tol)
    }

    /// The chain's next `z` from `z` under `u`.
    pub fn step(&self, z: [f64; 3], u: f64) -> [f64; 3] {
        let m = &self.a_mat;
        [0, 1, 2].map(|i| m[i][0] * z[0] + m[i][1] * z[1] + m[i][2] * z[2] + self.b[i] * u)
    }
}

/// The supervisor's safe law: an explicit MPC's table on the model's own chains, and the chains'
/// polytopes its first move is projected into (`mca_explicit::safe` builds both).
#[derive(Clone, Debug)]
pub struct SafeTable {
    /// The table: its parameter is `[x (the first nx states), r (one reference per output)]`,
    /// its input sequence two moves of every input.
    pub table: crate::Table,
    /// The chains' polytopes.
    pub sets: Vec<ChainPolytope>,
}

/// The most parameters and inputs of a safe table's lookup (kept on the stack).
const MAX_SAFE: usize = 32;

/// A safe table's file: its table's own format, and the polytopes.
#[derive(serde::Serialize, serde::Deserialize)]
struct Stored {
    table: Vec<u8>,
    sets: Vec<ChainPolytope>,
}

impl SafeTable {
    /// Its bytes (the table's own format inside).
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_allocvec(&Stored {
            table: self.table.to_bytes(),
            sets: self.sets.clone(),
        })
        .unwrap_or_default()
    }

    /// A safe table from [`Self::to_bytes`]'s bytes, its table validated as a table file is;
    /// `origin` names them in the error. Whether its polytopes are a configuration's own is the
    /// supervisor's check when it is installed.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, crate::TableError> {
        let s: Stored = postcard::from_bytes(bytes).map_err(|e| crate::TableError::Decode {
            path: origin.to_owned(),
            message: e.to_string(),
        })?;
        let table = crate::Table::from_bytes(&s.table, origin)?;
        let finite = |p: &ChainPolytope| {
            p.rows
                .iter()
                .all(|(g, h)| g.iter().chain([h]).all(|v| v.is_finite()))
        };
        if !s.sets.iter().all(finite) {
            return Err(crate::TableError::Invalid {
                path: origin.to_owned(),
                message: "a polytope row is not finite".into(),
            });
        }
        Ok(Self {
            table,
            sets: s.sets,
        })
    }

    /// The states of the parameter.
    pub fn nx(&self) -> usize {
        self.table.mpc.nx()
    }

    /// The law's first move at the state `x` for the references `r`, each chain's input
    /// projected into the interval of inputs that put the chain's next state inside its
    /// polytope (and inside the input's bounds); a group of chains of which one has no such
    /// interval (its state cannot reach its polytope in one step) takes the braking law's
    /// inputs `brake` instead. `false`, and `u` untouched, where the table has no region there,
    /// an input is missing, or every group takes the braking law's inputs. Allocates nothing.
    ///
    /// Each chain's next state is then inside its polytope, from which the braking law's
    /// rollout keeps its limits, or on the braking law's own rollout from a state the rule
    /// accepted: the command passes the rule by construction wherever the state was reached by
    /// an admissible command (the rule checks it all the same).
    pub fn command(&self, x: &[f64], r: &[f64], brake: &[f64], u: &mut [f64]) -> bool {
        let (nx, ny) = (self.table.mpc.nx(), self.table.mpc.ny());
        let nu = self.table.mpc.nu();
        if self.table.n_p > MAX_SAFE
            || self.table.n_u > MAX_SAFE
            || x.len() < nx
            || r.len() < ny
            || u.len() < nu
            || brake.len() < nu
        {
            return false;
        }
        let mut p = [0.0; MAX_SAFE];
        p[..nx].copy_from_slice(&x[..nx]);
        p[nx..nx + ny].copy_from_slice(&r[..ny]);
        let mut moves = [0.0; MAX_SAFE];
        if !matches!(
            self.table
                .evaluate(&p[..self.table.n_p], &mut moves[..self.table.n_u]),
            crate::Lookup::Inside(_)
        ) {
            return false;
        }
        // per chain: its projected input, or None; a group with a None brakes
        let mut first = [0.0; MAX_SAFE];
        let mut braked = [false; MAX_SAFE];
        for s in &self.sets {
            if s.u >= nu || s.group >= MAX_SAFE || s.q.max(s.r).max(s.a) >= nx {
                return false;
            }
            let Some(&bounds) = self.table.mpc.u_bounds.get(s.u) else {
                return false;
            };
            let v = moves[s.u];
            match s.interval([x[s.q], x[s.r], x[s.a]], bounds) {
                Some((lo, hi)) if v.is_finite() => first[s.u] = v.clamp(lo, hi),
                _ => braked[s.group] = true,
            }
        }
        let mut any = false;
        for s in &self.sets {
            if braked[s.group] {
                first[s.u] = brake[s.u];
            } else {
                any = true;
            }
        }
        if !any {
            return false;
        }
        u[..nu].copy_from_slice(&first[..nu]);
        true
    }
}

impl ChainPolytope {
    /// The inputs within `(lo, hi)` that put the next state from `z` inside the polytope, as an
    /// interval; `None` where there is none.
    pub fn interval(&self, z: [f64; 3], (mut lo, mut hi): (f64, f64)) -> Option<(f64, f64)> {
        if !z.iter().all(|v| v.is_finite()) {
            return None;
        }
        let free = self.step(z, 0.0);
        for (g, h) in &self.rows {
            // g' (A z + b u) <= h
            let c = g[0] * self.b[0] + g[1] * self.b[1] + g[2] * self.b[2];
            let d = h - (g[0] * free[0] + g[1] * free[1] + g[2] * free[2]);
            if c > 1e-12 {
                hi = hi.min(d / c);
            } else if c < -1e-12 {
                lo = lo.max(d / c);
            } else if d < 0.0 {
                return None;
            }
        }
        (lo <= hi).then_some((lo, hi))
    }
}

//! The look-up table: per block, regions `H q <= k` with affine laws `U = F q + g`, in scaled
//! parameters `q = (p - centre) / half_width`; its file format; point location.
//!
//! Half-planes are stored once and shared by the regions that use them (a facet between two
//! regions is one half-plane, referenced with opposite signs); identical laws are stored once.
//! Large blocks carry a k-d tree over the regions' bounding boxes, so that a lookup tests a few
//! regions instead of all.
//!
//! File: `MCATABLE` | format version (u32, little endian) | FNV-1a 64 checksum of the payload |
//! payload (postcard: the linear MPC it was built from, build metadata, the blocks).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::mpc::LinearMpc;

/// The file format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"MCATABLE";
/// Most parameters of one block (a lookup keeps them on the stack).
pub const MAX_BLOCK_PARAMS: usize = 16;
/// Most blocks of a table a lookup handles.
pub const MAX_BLOCKS: usize = 8;
/// A half-plane may be violated by this much (in scaled parameters) and still count as inside.
pub const LOOKUP_TOL: f64 = 1e-9;

/// One region: a slice of signed half-plane references and a law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableRegion {
    /// First reference in [`TableBlock::refs`].
    pub start: u32,
    /// Number of references.
    pub len: u32,
    /// Index of the law.
    pub law: u32,
}

/// A k-d tree node over the regions' bounding boxes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Node {
    /// Split on `q[axis] <= value`: regions reaching below go left, above go right.
    Split {
        /// Parameter axis.
        axis: u16,
        /// Split value.
        value: f64,
        /// Child for `q[axis] <= value`.
        left: u32,
        /// Child for `q[axis] > value`.
        right: u32,
    },
    /// Candidate regions.
    Leaf {
        /// First index in [`TableBlock::leaf_regions`].
        start: u32,
        /// Count.
        len: u32,
    },
}

/// The table of one independent block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableBlock {
    /// Parameters of the full problem this block reads.
    pub p_idx: Vec<u16>,
    /// Inputs of the full sequence it writes.
    pub u_idx: Vec<u16>,
    /// Centre of the parameter box.
    pub centre: Vec<f64>,
    /// `1 / half_width` of the parameter box.
    pub inv_half: Vec<f64>,
    /// Unique half-planes, `np` coefficients each.
    pub h: Vec<f64>,
    /// Their offsets.
    pub k: Vec<f64>,
    /// Signed references: `+(i+1)` is `h_i q <= k_i`, `-(i+1)` is `h_i q >= k_i`.
    pub refs: Vec<i32>,
    /// Regions.
    pub regions: Vec<TableRegion>,
    /// Unique laws, `nu * np + nu` numbers each (`F` row-major, then `g`).
    pub laws: Vec<f64>,
    /// The k-d tree (empty: sequential search).
    pub tree: Vec<Node>,
    /// Region lists of the tree's leaves.
    pub leaf_regions: Vec<u32>,
}

/// What the table was built from and how long it took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableMeta {
    /// Build time, ms.
    pub build_ms: f64,
    /// LPs solved.
    pub lps: u64,
}

/// The look-up table of an explicit MPC.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// The problem it solves.
    pub mpc: LinearMpc,
    /// Build metadata.
    pub meta: TableMeta,
    /// Number of parameters of the full problem.
    pub n_p: usize,
    /// Number of inputs of the full sequence.
    pub n_u: usize,
    /// The blocks.
    pub blocks: Vec<TableBlock>,
}

/// Result of a lookup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lookup {
    /// Inside a region: its index (blocks combined in mixed radix, block 0 fastest).
    Inside(usize),
    /// Outside every region (the QP is infeasible there, or the parameter is outside the box).
    Outside,
}

/// A table file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Reading or writing failed.
    #[error("table file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a table file.
    #[error("table file {0}: not a motion-cueing table (bad magic bytes)")]
    NotATable(String),
    /// Another format version.
    #[error("table file {path}: format version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        path: String,
        /// In the file.
        found: u32,
        /// Supported.
        expected: u32,
    },
    /// The checksum does not match: the file is corrupted.
    #[error("table file {0}: corrupted (checksum mismatch)")]
    Corrupt(String),
    /// The payload does not decode.
    #[error("table file {path}: cannot decode: {message}")]
    Decode {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// Decoded, but its contents break an invariant the lookup relies on (an index out of
    /// range, a non-finite number, a tree that does not descend).
    #[error("table file {path}: invalid contents: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Which invariant, where.
        message: String,
    },
    /// Built for another configuration.
    #[error("table file {path} was built for another configuration: {differences}")]
    Config {
        /// The file.
        path: String,
        /// Which parts differ.
        differences: String,
    },
}

impl Table {
    /// Locates `p` (length [`Self::n_p`]) and writes the whole input sequence into `u` (length
    /// [`Self::n_u`]). Allocates nothing. On `Outside`, `u` is left as it was.
    pub fn evaluate(&self, p: &[f64], u: &mut [f64]) -> Lookup {
        if p.len() < self.n_p || u.len() < self.n_u {
            return Lookup::Outside;
        }
        // locate every block first (scaled parameters kept on the stack), so that `u` is
        // untouched on a miss; tables with more than MAX_BLOCKS blocks are refused at lookup
        if self.blocks.len() > MAX_BLOCKS {
            return Lookup::Outside;
        }
        let mut q = [[0.0f64; MAX_BLOCK_PARAMS]; MAX_BLOCKS];
        let mut found = [0u32; MAX_BLOCKS];
        let mut index = 0usize;
        let mut radix = 1usize;
        for (bi, b) in self.blocks.iter().enumerate() {
            let np = b.p_idx.len().min(MAX_BLOCK_PARAMS);
            for t in 0..np {
                q[bi][t] = (p[b.p_idx[t] as usize] - b.centre[t]) * b.inv_half[t];
            }
            let Some(r) = b.locate(&q[bi][..np]) else {
                return Lookup::Outside;
            };
            found[bi] = r;
            index = index.saturating_add((r as usize).saturating_mul(radix));
            radix = radix.saturating_mul(b.regions.len().max(1));
        }
        for (bi, b) in self.blocks.iter().enumerate() {
            let np = b.p_idx.len().min(MAX_BLOCK_PARAMS);
            b.apply_law(b.regions[found[bi] as usize].law, &q[bi][..np], u);
        }
        Lookup::Inside(index)
    }

    /// Total regions over the blocks.
    pub fn region_count(&self) -> usize {
        self.blocks.iter().map(|b| b.regions.len()).sum()
    }

    /// The file bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = postcard::to_allocvec(self).unwrap_or_default();
        let mut out = Vec::with_capacity(payload.len() + 20);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&mca_model::checksum::fnv1a(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Decodes file bytes (`origin` names the file in errors).
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, TableError> {
        if bytes.len() < 20 || &bytes[..8] != MAGIC {
            return Err(TableError::NotATable(origin.to_owned()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != FORMAT_VERSION {
            return Err(TableError::Version {
                path: origin.to_owned(),
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        let mut sum = [0u8; 8];
        sum.copy_from_slice(&bytes[12..20]);
        let payload = &bytes[20..];
        if u64::from_le_bytes(sum) != mca_model::checksum::fnv1a(payload) {
            return Err(TableError::Corrupt(origin.to_owned()));
        }
        let t: Self = postcard::from_bytes(payload).map_err(|e| TableError::Decode {
            path: origin.to_owned(),
            message: e.to_string(),
        })?;
        // a valid checksum says the bytes are the ones written, not that what was written is
        // sound (a file made by another tool, or mutated and re-summed): every index and number
        // the lookup reads is checked once here, so that a lookup cannot panic
        t.validate().map_err(|message| TableError::Invalid {
            path: origin.to_owned(),
            message,
        })?;
        Ok(t)
    }

    /// Checks every invariant [`Self::evaluate`] relies on; the error names the block and part.
    pub fn validate(&self) -> Result<(), String> {
        let (n_p, n_u) = (
            self.mpc.nx() + self.mpc.ny(),
            self.mpc.nu() * self.mpc.horizon,
        );
        if self.n_p != n_p || self.n_u != n_u {
            return Err(format!(
                "{} parameters and {} inputs, its problem has {n_p} and {n_u}",
                self.n_p, self.n_u
            ));
        }
        if self.blocks.is_empty() || self.blocks.len() > MAX_BLOCKS {
            return Err(format!("{} blocks (1 to {MAX_BLOCKS})", self.blocks.len()));
        }
        for (bi, b) in self.blocks.iter().enumerate() {
            b.validate(n_p, n_u)
                .map_err(|e| format!("block {bi}: {e}"))?;
        }
        Ok(())
    }

    /// Writes the table file.
    pub fn save(&self, path: &Path) -> Result<(), TableError> {
        std::fs::write(path, self.to_bytes()).map_err(|source| TableError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads a table file and checks that it was built for `expected`.
    pub fn load(path: &Path, expected: &LinearMpc) -> Result<Self, TableError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| TableError::Io {
            path: origin.clone(),
            source,
        })?;
        let t = Self::from_bytes(&bytes, &origin)?;
        let diff = differences(&t.mpc, expected);
        if !diff.is_empty() {
            return Err(TableError::Config {
                path: origin,
                differences: diff.join(", "),
            });
        }
        Ok(t)
    }
}

/// The parts in which two problems differ, named.
pub fn differences(a: &LinearMpc, b: &LinearMpc) -> Vec<String> {
    let mut d = Vec::new();
    if a.horizon != b.horizon {
        d.push(format!("horizon {} (expected {})", a.horizon, b.horizon));
    }
    if a.a != b.a || a.b != b.b {
        d.push("model matrices (time step)".to_owned());
    }
    if a.c != b.c || a.d != b.d {
        d.push("output matrices (gravity)".to_owned());
    }
    if a.w_y != b.w_y || a.w_u != b.w_u {
        d.push("weights".to_owned());
    }
    if a.x_bounds != b.x_bounds {
        d.push("state bounds".to_owned());
    }
    if a.u_bounds != b.u_bounds {
        d.push("input bounds".to_owned());
    }
    if a.param_box != b.param_box {
        d.push("parameter box (reference bound)".to_owned());
    }
    d
}

impl TableBlock {
    #[inline]
    fn halfplane_ok(&self, r: i32, q: &[f64]) -> bool {
        let np = q.len();
        let i = (r.unsigned_abs() - 1) as usize;
        let h = &self.h[i * np..(i + 1) * np];
        let mut v = 0.0;
        for t in 0..np {
            v += h[t] * q[t];
        }
        if r > 0 {
            v <= self.k[i] + LOOKUP_TOL
        } else {
            v >= self.k[i] - LOOKUP_TOL
        }
    }

    #[inline]
    /// Checks the block's invariants against a problem of `n_p` parameters and `n_u` inputs.
    pub fn validate(&self, n_p: usize, n_u: usize) -> Result<(), String> {
        let np = self.p_idx.len();
        let nu = self.u_idx.len();
        if np == 0 || np > MAX_BLOCK_PARAMS {
            return Err(format!("{np} parameters (1 to {MAX_BLOCK_PARAMS})"));
        }
        if nu == 0 {
            return Err("no inputs".into());
        }
        if let Some(i) = self.p_idx.iter().find(|&&i| i as usize >= n_p) {
            return Err(format!("parameter index {i} (the problem has {n_p})"));
        }
        if let Some(i) = self.u_idx.iter().find(|&&i| i as usize >= n_u) {
            return Err(format!("input index {i} (the problem has {n_u})"));
        }
        if self.centre.len() != np || self.inv_half.len() != np {
            return Err("box centre or width of the wrong length".into());
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&self.centre) || !finite(&self.inv_half) || !finite(&self.h) {
            return Err("a non-finite box or half-plane number".into());
        }
        if !finite(&self.k) || !finite(&self.laws) {
            return Err("a non-finite offset or law number".into());
        }
        let n_h = self.k.len();
        if self.h.len() != n_h * np {
            return Err(format!(
                "{} half-plane coefficients for {n_h} half-planes of {np}",
                self.h.len()
            ));
        }
        if let Some(r) = self
            .refs
            .iter()
            .find(|&&r| r == 0 || r.unsigned_abs() as usize > n_h)
        {
            return Err(format!("half-plane reference {r} ({n_h} half-planes)"));
        }
        let stride = nu * np + nu;
        if !self.laws.len().is_multiple_of(stride) {
            return Err(format!(
                "{} law numbers, not a multiple of {stride}",
                self.laws.len()
            ));
        }
        let n_laws = self.laws.len() / stride;
        for (ri, r) in self.regions.iter().enumerate() {
            if u64::from(r.start) + u64::from(r.len) > self.refs.len() as u64 {
                return Err(format!("region {ri}: references beyond the list"));
            }
            if r.law as usize >= n_laws {
                return Err(format!("region {ri}: law {} ({n_laws} laws)", r.law));
            }
        }
        let n_r = self.regions.len();
        if let Some(r) = self.leaf_regions.iter().find(|&&r| r as usize >= n_r) {
            return Err(format!("tree leaf region {r} ({n_r} regions)"));
        }
        let n_t = self.tree.len();
        for (ni, node) in self.tree.iter().enumerate() {
            match *node {
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    // children come after their parent: the descent ends
                    let child = |c: u32| (c as usize) > ni && (c as usize) < n_t;
                    if axis as usize >= np || !value.is_finite() || !child(left) || !child(right) {
                        return Err(format!("tree node {ni}: a bad split"));
                    }
                }
                Node::Leaf { start, len } => {
                    if u64::from(start) + u64::from(len) > self.leaf_regions.len() as u64 {
                        return Err(format!("tree node {ni}: a leaf beyond the region list"));
                    }
                }
            }
        }
        Ok(())
    }

    fn region_contains(&self, ri: usize, q: &[f64]) -> bool {
        let reg = &self.regions[ri];
        let refs = &self.refs[reg.start as usize..(reg.start + reg.len) as usize];
        refs.iter().all(|&r| self.halfplane_ok(r, q))
    }

    /// The region containing scaled point `q`, if any.
    pub fn locate(&self, q: &[f64]) -> Option<u32> {
        // (a NaN fails the comparison and is refused too)
        if !q.iter().all(|v| v.abs() <= 1.0 + LOOKUP_TOL) {
            return None;
        }
        if self.tree.is_empty() {
            return (0..self.regions.len())
                .find(|&ri| self.region_contains(ri, q))
                .map(|ri| ri as u32);
        }
        let mut node = 0usize;
        loop {
            match self.tree.get(node)? {
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    node = if q[*axis as usize] <= *value {
                        *left as usize
                    } else {
                        *right as usize
                    };
                }
                Node::Leaf { start, len } => {
                    let list = &self.leaf_regions[*start as usize..(*start + *len) as usize];
                    return list
                        .iter()
                        .copied()
                        .find(|&ri| self.region_contains(ri as usize, q));
                }
            }
        }
    }

    #[inline]
    fn apply_law(&self, law: u32, q: &[f64], u: &mut [f64]) {
        let (nu, np) = (self.u_idx.len(), q.len());
        let stride = nu * np + nu;
        let l = &self.laws[law as usize * stride..(law as usize + 1) * stride];
        for r in 0..nu {
            let mut v = l[nu * np + r];
            for c in 0..np {
                v += l[r * np + c] * q[c];
            }
            u[self.u_idx[r] as usize] = v;
        }
    }
}

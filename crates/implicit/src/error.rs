//! What set-up refuses: a setting out of range, a layout that does not fit the QP, a guess of
//! the wrong length.

/// Misuse found at set-up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// A setting out of range.
    #[error("NMPC setting {name} = {value}: {reason}")]
    Setting {
        /// Setting.
        name: &'static str,
        /// Value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// A stage's constraint rows do not fit its QP.
    #[error("stage {stage} needs {rows} constraint rows, the QP holds {capacity}")]
    TooManyRows {
        /// The stages.
        stage: &'static str,
        /// Rows needed.
        rows: usize,
        /// Rows a stage holds.
        capacity: usize,
    },
    /// A constraint row has more entries than a QP row holds.
    #[error("a constraint row of stage {stage} has {entries} entries, a QP row holds {capacity}")]
    RowTooLong {
        /// The stages.
        stage: &'static str,
        /// Entries needed.
        entries: usize,
        /// Entries a row holds.
        capacity: usize,
    },
    /// A solver of other dimensions than the problem's degrees of freedom.
    #[error("a {dof}-DoF problem has {want} states, this solver {got}")]
    Dimensions {
        /// The problem's degrees of freedom.
        dof: u8,
        /// The states it plans.
        want: usize,
        /// The solver's.
        got: usize,
    },
    /// The QP could not be made.
    #[error("the NMPC's QP: {0}")]
    Qp(String),
    /// A guess of the wrong length.
    #[error("guess has {got} {what}, the horizon needs {want}")]
    GuessLength {
        /// States or inputs.
        what: &'static str,
        /// Given.
        got: usize,
        /// Needed.
        want: usize,
    },
}

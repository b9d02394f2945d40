//! [`EvalError`]: why an evaluation (or a domain index, or an input check) was refused.

use crate::Kernel;
use std::fmt;

/// Why an evaluation was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EvalError {
    /// An argument has the wrong size or shape; `arg` names it (`X`, `A`, `c`, `B`, `d`, `out`).
    Shape { arg: &'static str, message: String },
    /// The requested [`Kernel`] needs instructions this CPU lacks.
    KernelUnavailable(Kernel),
}

impl EvalError {
    pub(crate) fn shape(arg: &'static str, message: String) -> Self {
        EvalError::Shape { arg, message }
    }
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::Shape { arg, message } => write!(f, "`{arg}`: {message}"),
            EvalError::KernelUnavailable(k) => {
                write!(f, "kernel {k:?} is not supported by this CPU")
            }
        }
    }
}

impl std::error::Error for EvalError {}

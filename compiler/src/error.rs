//! Evaluation errors: a message, a place, a label, a hint, and the calls that led there.

use flock_grammar::Span;

use crate::diag::Diagnostic;

/// An error found while evaluating a program (boxed: errors are rare, results are common).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}", .0.message)]
pub struct EvalError(Box<EvalErrorData>);

/// The fields of an [`EvalError`].
#[derive(Clone, Debug, PartialEq)]
pub struct EvalErrorData {
    /// A stable code (see docs/language.md).
    pub code: &'static str,
    /// The problem.
    pub message: String,
    /// Where.
    pub span: Span,
    /// A short label for the span.
    pub label: String,
    /// How to fix it.
    pub help: String,
    /// "while calling `f`" notes, innermost first.
    pub notes: Vec<String>,
    /// Whether `span` points into standard-library source rather than the user's program; the
    /// evaluator moves such errors to the user's call before reporting them.
    pub foreign: bool,
}

impl std::ops::Deref for EvalError {
    type Target = EvalErrorData;
    fn deref(&self) -> &EvalErrorData {
        &self.0
    }
}

impl std::ops::DerefMut for EvalError {
    fn deref_mut(&mut self) -> &mut EvalErrorData {
        &mut self.0
    }
}

impl EvalError {
    /// An error with a code, message and place.
    pub fn new(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        EvalError(Box::new(EvalErrorData {
            code,
            message: message.into(),
            span,
            label: String::new(),
            help: String::new(),
            notes: Vec::new(),
            foreign: false,
        }))
    }

    /// Sets the help line.
    pub fn help(mut self, help: impl Into<String>) -> Self {
        self.0.help = help.into();
        self
    }

    /// Sets the label.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.0.label = label.into();
        self
    }

    /// Adds a note.
    pub fn note(mut self, note: impl Into<String>) -> Self {
        self.0.notes.push(note.into());
        self
    }
}

impl From<EvalError> for Diagnostic {
    fn from(e: EvalError) -> Self {
        let e = *e.0;
        let mut d = Diagnostic::error(e.code, e.message, e.span)
            .with_label(e.label)
            .with_help(e.help);
        d.notes = e.notes;
        d
    }
}

/// Returns early with an [`EvalError`]: `bail!(code, span, "message {}", x; help = "...")`.
#[macro_export]
macro_rules! bail {
    ($code:expr, $span:expr, $($fmt:expr),+ ; help = $($help:expr),+) => {
        return Err($crate::EvalError::new($code, format!($($fmt),+), $span).help(format!($($help),+)))
    };
    ($code:expr, $span:expr, $($fmt:expr),+) => {
        return Err($crate::EvalError::new($code, format!($($fmt),+), $span))
    };
}

/// The stable error codes.
pub mod codes {
    /// Syntax error.
    pub const SYNTAX: &str = "E0001";
    /// Unknown name.
    pub const UNKNOWN_NAME: &str = "E0101";
    /// Unknown attribute or method.
    pub const UNKNOWN_ATTR: &str = "E0102";
    /// Unknown module in an import.
    pub const UNKNOWN_MODULE: &str = "E0103";
    /// Wrong number of arguments.
    pub const ARITY: &str = "E0201";
    /// Unknown keyword argument.
    pub const UNKNOWN_KEYWORD: &str = "E0202";
    /// Argument of the wrong type.
    pub const ARG_TYPE: &str = "E0203";
    /// Operation on values of the wrong types.
    pub const OP_TYPE: &str = "E0204";
    /// A value that is not callable was called.
    pub const NOT_CALLABLE: &str = "E0205";
    /// Index out of range or of the wrong type.
    pub const INDEX: &str = "E0206";
    /// A branch on a value that depends on the point.
    pub const POINT_BRANCH: &str = "E0301";
    /// The program has no shape result, or it is 2D.
    pub const NO_RESULT: &str = "E0302";
    /// A distance function returned something other than a number.
    pub const BAD_DISTANCE: &str = "E0303";
    /// Arithmetic error at compile time (division by zero, overflow, NaN).
    pub const ARITH: &str = "E0304";
    /// The program compiles, but its shape cannot be flown: unbounded, empty, or too costly
    /// to bound.
    pub const NOT_FLYABLE: &str = "E0305";
    /// A `period` or `duration` that is not a positive, finite number of seconds.
    pub const BAD_TIMING: &str = "E0306";
    /// A construct Flock does not support (while, class, f-strings, recursion...).
    pub const UNSUPPORTED: &str = "E0401";
    /// A resource limit was hit.
    pub const LIMIT: &str = "E0501";
    /// Font or text problem.
    pub const TEXT: &str = "E0601";
    /// A bug in Flock.
    pub const INTERNAL: &str = "E0901";
    /// Warning: the result may be non-finite.
    pub const W_NONFINITE: &str = "W0101";
    /// Warning: a lenient reading of a Python habit.
    pub const W_LENIENT: &str = "W0102";
    /// Warning: a call with no effect.
    pub const W_NO_EFFECT: &str = "W0103";
    /// Warning (`check -n N`): the surface is too small for N drones at the flight spacing.
    pub const W_TOO_SMALL: &str = "W0201";
    /// Warning (`check -n N`): the shape reaches below the floor clearance.
    pub const W_BELOW_FLOOR: &str = "W0202";
    /// Warning (`check -n N`): the shape is unbounded, or has no inside.
    pub const W_UNBOUNDED: &str = "W0203";
    /// Warning: a zero or negative scale factor turns a shape inside out.
    pub const W_INSIDE_OUT: &str = "W0204";
    /// Warning (`check -n N`): the shape does not fit the flight volume.
    pub const W_OUTSIDE_VOLUME: &str = "W0205";
    /// Note: which shape was taken as the result.
    pub const N_RESULT: &str = "N0001";
    /// Note: the shape moves (the program reads the time `t`).
    pub const N_DYNAMIC: &str = "N0002";
}

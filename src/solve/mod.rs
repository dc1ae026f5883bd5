//! Solvers that know nothing of the models they fit.

mod gram;
pub(crate) mod lm;
pub(crate) mod subset;

//! Solvers that know nothing of the models they fit.

pub(crate) mod lm;

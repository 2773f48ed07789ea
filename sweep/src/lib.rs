//! Parameter sweeps, independent of what is swept: a [`grid::Grid`] of axes over dotted paths
//! (`jacobian_error.k=0:0.95:0.05`, `controller.law=paper,naive`), deterministic
//! [`grid::Shard`]s of it for batch schedulers, a parallel [`run::run`] over any closure with
//! a progress bar, and [`results`] that a stopped sweep resumes from and that shards merge
//! into.
#![deny(missing_docs)]

pub mod grid;
pub mod results;
pub mod run;

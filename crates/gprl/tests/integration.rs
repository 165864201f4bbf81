//! The integration tests of this crate, compiled as one test binary (one link and one copy
//! of the generic code they instantiate, instead of one per file); each file is a module.

mod action_search;
mod common;
mod increments;
mod periodic;
mod policy_iteration;
mod spectral_radius;
mod stable_planning;
mod support_sizes;

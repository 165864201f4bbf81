//! The integration tests of this crate, compiled as one test binary (one link and one copy
//! of the generic code they instantiate, instead of one per file); each file is a module.

mod cli;
mod every_member;
mod no_panic;
mod reliability;

//! The integration tests of this crate, compiled as one test binary (one link and one copy
//! of the generic code they instantiate, instead of one per file); each file is a module.

mod agent_files;
mod common;
mod continuous_actions;
mod derived_settings;
mod end_to_end;
mod fleet_wide;
mod golden_records;
mod icm_rank;
mod limits;
mod long_logs;
mod no_panic;
mod periodic_spec;
mod planners;
mod problem_spec;
mod readme_example;
mod reliability;
mod sparse_models;
mod validation;
mod yaw_rows;

//! fleet-coreg: filled by its own issue.

//! envs: filled by its own issue.

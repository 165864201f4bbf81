//! gprl: filled by its own issue.

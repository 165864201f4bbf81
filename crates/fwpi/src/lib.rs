//! fwpi: filled by its own issue.

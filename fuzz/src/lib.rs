//! What every target checks besides "no panic": outputs hold finite numbers only.

/// Whether every number is finite.
pub fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

/// Panics (a finding) when `xs` holds a non-finite number: an input must give an error instead.
pub fn assert_finite(what: &str, xs: &[f64]) {
    assert!(finite(xs), "{what}: non-finite output {xs:?}");
}

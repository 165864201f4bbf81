//! Numbers as the report and the claims print them.

/// A fraction as a whole percentage (`86%`), `—` for none.
pub fn pct(r: Option<f64>) -> String {
    r.map_or("—".into(), |r| format!("{:.0}%", 100.0 * r))
}

/// Four significant-ish digits: one decimal from 100, two from 10, scientific below 1e−3.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        format!("{v}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else if a >= 10.0 {
        format!("{v:.2}")
    } else if a != 0.0 && a < 1e-3 {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
    }
}

/// Two decimals, without "-0.00".
pub fn fixed2(v: f64) -> String {
    let s = format!("{v:.2}");
    if s == "-0.00" { "0.00".into() } else { s }
}

/// [`num`], `—` for none.
pub fn opt_num(v: Option<f64>) -> String {
    v.map_or("—".into(), num)
}

/// At most four decimals, trailing zeros dropped (0.6, 0.0929, 1000).
pub fn plain(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

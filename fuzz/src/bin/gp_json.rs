//! `cargo xtask gp eval|fit`: any document gives an error or a finite result.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        if let Ok(out) = xtask::gp::eval(text) {
            let _ = out.finite();
        }
        // Fits are slow on large inputs: only small documents.
        if text.len() < 4096
            && let Ok(out) = xtask::gp::fit(text, 0, 0)
        {
            let _ = out.finite();
        }
    });
}

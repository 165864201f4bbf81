//! `cargo xtask reproduce --config`: any file is refused or checked, never a panic.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(experiments) = serde_json::from_slice::<Vec<fwpi::Experiment>>(data) {
            for e in &experiments {
                let _ = e.check();
            }
        }
    });
}

//! Problem specs (`fwpi fit|learn --spec`): any file is refused or checked, never a panic.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(spec) = serde_json::from_slice::<fwpi::ProblemSpec>(data)
            && let Ok(problem) = spec.check()
        {
            let _ = problem.units().state_to_model(&[0.0; 3]);
        }
    });
}

//! Agent files (`fwpi act --agent`, `Agent::load`): any file is refused or loads, and a loaded
//! agent acts with finite actions or refuses the state.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Ok(saved) = serde_json::from_slice::<fwpi::SavedAgent>(data) else {
            return;
        };
        let Ok(agent) = fwpi::Agent::from_saved(saved) else {
            return;
        };
        for state in [&[-0.5, 0.0][..], &[0.0], &[1e308, -1e308], &[0.1, 0.2, 0.3]] {
            if let Ok(a) = agent.act(state) {
                fwpi_fuzz::assert_finite("action", &a);
            }
        }
    });
}

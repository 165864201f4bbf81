//! `cargo xtask env step`: any line gives an error or a next state with finite numbers.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Some((&first, rest)) = data.split_first() else {
            return;
        };
        let env = ["mountain-car", "cart-pole", "wind-farm"][usize::from(first % 3)];
        let member = usize::from(first / 3) % 9;
        let mut out = Vec::new();
        if fwpi::envs::step_json_lines(env, member, rest, &mut out).is_ok() {
            let text = String::from_utf8(out).expect("the answers are JSON text");
            assert!(!text.contains("null"), "non-finite answer: {text}");
        }
    });
}

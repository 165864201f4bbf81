//! `cargo xtask env step`: every line is answered with an error or a next state of finite numbers.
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
            for line in text.lines() {
                let answer: serde_json::Value =
                    serde_json::from_str(line).expect("every answer is one JSON line");
                if answer.get("error").is_none() {
                    let finite = answer["next_state"]
                        .as_array()
                        .expect("an answer without an error has a next state")
                        .iter()
                        .all(|v| v.as_f64().is_some_and(f64::is_finite));
                    assert!(finite, "non-finite answer: {line}");
                }
            }
        }
    });
}

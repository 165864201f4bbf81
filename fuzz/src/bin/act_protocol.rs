//! The `fwpi act` protocol (`fwpi::act_json_lines`): any bytes on the input get one JSON line
//! per non-blank line, an action of finite numbers or an error, and the exchange never ends
//! early.
use std::sync::OnceLock;

fn agent() -> &'static fwpi::Agent {
    static AGENT: OnceLock<fwpi::Agent> = OnceLock::new();
    AGENT.get_or_init(|| {
        let text = include_str!("../../seeds/agent_file/small.json");
        let saved: fwpi::SavedAgent = serde_json::from_str(text).unwrap();
        fwpi::Agent::from_saved(saved).unwrap()
    })
}

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let mut output = Vec::new();
        fwpi::act_json_lines(agent(), data, &mut output).unwrap();
        let lines = data.split(|&b| b == b'\n');
        let requests = lines
            .filter(|l| !l.is_empty() && !l.iter().all(u8::is_ascii_whitespace))
            .count();
        let text = String::from_utf8(output).unwrap();
        assert_eq!(
            text.lines().count(),
            requests,
            "one answer per request line"
        );
        for line in text.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            match v["action"].as_array() {
                Some(a) => assert!(a.iter().all(|x| x.as_f64().is_some_and(f64::is_finite))),
                None => assert!(v["error"].is_string(), "{line}"),
            }
        }
    });
}

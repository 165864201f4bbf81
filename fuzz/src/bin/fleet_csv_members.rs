//! Fleet data files of many members: every two input bytes name the member of one row, so
//! that a few kilobytes give thousands of members; the file is read with each member once, in
//! the order of appearance, and a member that is not there is refused by name.
use std::sync::OnceLock;

use fwpi::{BenchmarkName, FleetTransitions, Planner, ProblemSpec, ValidProblem};

fn problem() -> &'static ValidProblem {
    static PROBLEM: OnceLock<ValidProblem> = OnceLock::new();
    PROBLEM.get_or_init(|| {
        ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)
            .unwrap()
            .check()
            .unwrap()
    })
}

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let mut text = String::from("member,position,velocity,force,next_position,next_velocity\n");
        let mut names = Vec::new();
        for pair in data.chunks(2) {
            let id = pair.iter().fold(0u32, |a, &b| a * 256 + u32::from(b));
            let name = format!("m{id}");
            text.push_str(&format!("{name},-0.5,0.01,0,-0.49,0.0\n"));
            if !names.contains(&name) {
                names.push(name);
            }
        }
        match FleetTransitions::from_reader(text.as_bytes(), "fuzz.csv", problem()) {
            Ok(fleet) => {
                assert_eq!(fleet.members, names);
                let rows: usize = fleet.batches.iter().map(Vec::len).sum();
                assert_eq!(rows, data.chunks(2).count());
                assert!(fleet.target("not-a-member").is_err());
            }
            // Only an empty file has no transitions.
            Err(e) => assert!(data.is_empty(), "{e}"),
        }
    });
}

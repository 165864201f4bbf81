//! Inputs whose cost comes from their size: a spec check that would take hours, a CSV of many
//! members, an agent file whose values overflow. Each is refused or handled at once.

use fwpi::{Agent, FleetTransitions, ModelKind, Planner, ProblemSpec, SavedAgent};

fn mountain_car() -> ProblemSpec {
    ProblemSpec::builtin(fwpi::BenchmarkName::MountainCar, Planner::Stable).unwrap()
}

#[test]
fn the_spec_check_of_a_huge_maximin_design_is_refused_by_its_cost() {
    let mut spec = mountain_car();
    // A million points, one candidate: O(N²) distances and N × N matrices.
    spec.support.as_mut().unwrap().design = fwpi::gprl::SupportDesign::MaximinLatinHypercube {
        points: 1_000_000,
        candidates: 1,
    };
    let err = spec.check().unwrap_err().to_string();
    assert!(err.contains("bytes"), "{err}");
    // Within the memory, but a search over 10⁴ pairs × 10⁵ candidates.
    spec.support.as_mut().unwrap().design = fwpi::gprl::SupportDesign::MaximinLatinHypercube {
        points: 20_000,
        candidates: 1000,
    };
    let err = spec.check().unwrap_err().to_string();
    assert!(err.contains("pairs"), "{err}");
    // A large design with one candidate checks without the search.
    spec.support.as_mut().unwrap().design = fwpi::gprl::SupportDesign::MaximinLatinHypercube {
        points: 20_000,
        candidates: 1,
    };
    spec.check().unwrap();
}

#[test]
fn a_csv_of_many_members_is_read_in_one_pass() {
    let problem = mountain_car().check().unwrap();
    let mut text = String::from("member,position,velocity,force,next_position,next_velocity\n");
    for m in 0..100_000 {
        text.push_str(&format!("m{m},-0.5,0,0,-0.5,0\n"));
    }
    let data = FleetTransitions::from_reader(text.as_bytes(), "many.csv", &problem).unwrap();
    assert_eq!(data.members.len(), 100_000);
    assert_eq!(data.members[99_999], "m99999");
    let err = data.target("nobody").unwrap_err().to_string();
    assert!(err.contains("no member \"nobody\""));
}

#[test]
fn an_agent_whose_values_would_overflow_is_refused_at_load() {
    let problem = mountain_car().check().unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/data/mountain-car-fleet.csv");
    let data = FleetTransitions::read_csv(&path, &problem).unwrap();
    let agent = fwpi::learn_from_data(&problem, &data, "target", ModelKind::Fleet, 0).unwrap();
    let mut saved: serde_json::Value = serde_json::to_value(agent.to_saved().unwrap()).unwrap();
    let beta = saved["policy"]["value"]["beta"].as_array_mut().unwrap();
    for b in beta.iter_mut() {
        *b = serde_json::json!(1e308);
    }
    let saved: SavedAgent = serde_json::from_value(saved).unwrap();
    let err = Agent::from_saved(saved).unwrap_err().to_string();
    assert!(err.contains("overflow"), "{err}");
    // The agent as learned acts on a state of the box.
    assert!(agent.act(&[-0.5, 0.0]).is_ok());
}

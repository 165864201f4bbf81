use fwpi::{Agent, Benchmark, Case, ModelKind, TargetType, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The paper's mountain-car fleet under fwpi's stable planner, with only five target samples.
    let bench = Benchmark::mountain_car().stable().with_target_samples(5);
    let case = Case {
        benchmark: bench,
        level: None,
    };
    let out = run("my-study", &case, TargetType::Learned(ModelKind::Fleet), 7)?;
    let record = &out.record;
    println!(
        "metric {:.1}, reached the goal: {:?}",
        record.metric, record.success
    );
    if let Some(corr) = &record.correlation {
        println!("corr(target, source A) for Δposition: {:.2}", corr[0][0][1]);
    }
    let path = std::env::temp_dir().join("fwpi-readme-agent.json");
    out.agent.save(&path)?; // act later without refitting
    let action = Agent::load(&path)?.act(&[-0.5, 0.0])?; // gymnasium's units
    println!("action at (−0.5, 0): {action:?}");
    Ok(())
}

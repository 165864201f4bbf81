//! The built-in benchmarks as problem specs, in the units of their real systems.

use envs::{CartPole, MountainCar, Termination, TurbineRow, YawRow, YawRowConfig};

use crate::error::{FwpiError, Result};
use crate::experiment::Benchmark;
use crate::names::BenchmarkName;
use crate::planner::Planner;
use crate::support::SupportSpec;

use super::spec::{
    ActionDimSpec, ActionSpec, DimBound, ProblemSpec, Region, RewardTerm, StateDimSpec,
    TerminationSpec,
};
use super::units::DimUnits;

/// An action dimension of a built-in system in its data units: name, box, and the data units of
/// one model unit.
struct DataDim {
    name: String,
    low: f64,
    high: f64,
    scale: f64,
}

impl DataDim {
    fn units(&self) -> DimUnits {
        DimUnits {
            name: self.name.clone(),
            scale: self.scale,
            offset: 0.0,
        }
    }
}

/// The data units of a built-in system: gymnasium's observation and action units for mountain
/// car and cart-pole, degrees and watts for the turbine row; and its terminal region (data
/// units).
struct DataUnits {
    /// Name, the data units of one model unit and the data value of model value 0 (the box is
    /// the benchmark's sampling box).
    state: Vec<DimUnits>,
    action: Vec<DataDim>,
    region: Option<Region>,
}

fn unit(name: &str, scale: f64) -> DimUnits {
    DimUnits {
        name: name.into(),
        scale,
        offset: 0.0,
    }
}

fn dim(name: &str, low: f64, high: f64, scale: f64) -> DataDim {
    DataDim {
        name: name.into(),
        low,
        high,
        scale,
    }
}

fn data_units(name: BenchmarkName) -> DataUnits {
    match name {
        // gymnasium's MountainCarContinuous-v0: velocity in its raw units (the model's is v/0.07).
        BenchmarkName::MountainCar => DataUnits {
            state: vec![
                unit("position", 1.0),
                unit("velocity", MountainCar::MAX_SPEED),
            ],
            action: vec![dim("force", -1.0, 1.0, 1.0)],
            region: Some(Region::Inside(vec![
                DimBound {
                    dim: "position".into(),
                    low: Some(MountainCar::GOAL_POSITION),
                    high: None,
                },
                DimBound {
                    dim: "velocity".into(),
                    low: Some(0.0),
                    high: None,
                },
            ])),
        },
        // gymnasium's CartPole-v1 with the force itself as the action (its discrete action 1 is
        // +10 N, 0 is −10 N).
        BenchmarkName::CartPole => DataUnits {
            state: vec![
                unit("x", 1.0),
                unit("x_dot", 1.0),
                unit("theta", 1.0),
                unit("theta_dot", 1.0),
            ],
            action: vec![dim(
                "force",
                -CartPole::FORCE_MAG,
                CartPole::FORCE_MAG,
                CartPole::FORCE_MAG,
            )],
            region: Some(Region::Outside(vec![
                DimBound {
                    dim: "x".into(),
                    low: Some(-CartPole::X_THRESHOLD),
                    high: Some(CartPole::X_THRESHOLD),
                },
                DimBound {
                    dim: "theta".into(),
                    low: Some(-CartPole::THETA_THRESHOLD),
                    high: Some(CartPole::THETA_THRESHOLD),
                },
            ])),
        },
        // Yaws in degrees (the model's are yaw/45°), yaw changes in degrees, power in watts
        // (the model's in 10 kW).
        BenchmarkName::WindFarm => DataUnits {
            state: vec![
                unit("yaw_up", TurbineRow::MAX_YAW_DEG),
                unit("yaw_down", TurbineRow::MAX_YAW_DEG),
                unit("power", TurbineRow::POWER_UNIT_W),
            ],
            action: vec![
                dim("turn_up", -1.0, 1.0, 1.0),
                dim("turn_down", -1.0, 1.0, 1.0),
            ],
            region: None,
        },
        // As the two-turbine row: yaws in degrees (the model's are yaw/45°), yaw changes in
        // degrees, the total power in watts (the model's is the power above zero yaw in
        // N × 5 kW); turbine 1 is upstream.
        BenchmarkName::YawRow(n) => {
            let row = YawRow::new(YawRowConfig::new(n.turbines()))
                .expect("the target rows of 2 to 8 turbines are valid");
            let k = n.controlled();
            let mut state: Vec<DimUnits> = (1..=k)
                .map(|i| unit(&format!("yaw_{i}"), YawRow::MAX_YAW_DEG))
                .collect();
            state.push(DimUnits {
                name: "power".into(),
                scale: row.power_unit_w(),
                offset: row.power_offset_w(),
            });
            DataUnits {
                state,
                action: (1..=k)
                    .map(|i| dim(&format!("turn_{i}"), -1.0, 1.0, 1.0))
                    .collect(),
                region: None,
            }
        }
    }
}

impl ProblemSpec {
    /// The built-in benchmark `name` under `planner` as a spec: the template a user edits for
    /// their own system.
    pub fn builtin(name: BenchmarkName, planner: Planner) -> Result<Self> {
        let benchmark = Benchmark::paper(name);
        Self::of(&match planner {
            Planner::Paper => benchmark,
            Planner::Stable => benchmark.stable(),
        })
    }

    /// The problem a benchmark's runs solve, in the data units of its real system. Checked, it
    /// gives the target environment's action grid, reward, terminal states and support box
    /// bit for bit (the spec's numbers are chosen so that they convert back exactly), so that
    /// learning from the spec is learning as the benchmark does.
    pub fn of(benchmark: &Benchmark) -> Result<Self> {
        let fleet = benchmark.fleet()?;
        let env = fleet.target();
        let table = data_units(benchmark.name);
        let env_dims = env.state_dims();
        if env_dims.len() != table.state.len() || env.action_dim() != table.action.len() {
            return Err(FwpiError::Invalid(format!(
                "the {} fleet's dimensions differ from its data units",
                benchmark.name
            )));
        }
        let state_units: Vec<DimUnits> = table.state.clone();
        let action_units: Vec<DimUnits> = table.action.iter().map(DataDim::units).collect();
        // The state box is where the benchmark draws its transitions: the box to collect data in.
        let state = env_dims
            .iter()
            .zip(env.sampling_bounds())
            .zip(&state_units)
            .map(|((e, (lo, hi)), u)| StateDimSpec {
                name: u.name.clone(),
                low: u.to_data_exact(lo),
                high: u.to_data_exact(hi),
                scale: u.scale,
                offset: u.offset,
                model_input: e.model_input,
                output: e.output,
                periodic: false,
                limit: None,
            })
            .collect();
        let increments = env.increments();
        let action = ActionSpec {
            search: benchmark.action_search,
            dims: table
                .action
                .iter()
                .enumerate()
                .map(|(k, d)| {
                    let moved = increments.iter().find(|i| i.action == k);
                    if let Some(i) = moved {
                        // The spec's increment is s' = s + a in data units, which is the env's
                        // only if its factor is the ratio of the units' scales.
                        if i.factor != d.scale / state_units[i.state].scale || i.offset != 0.0 {
                            return Err(FwpiError::Invalid(format!(
                                "the {} fleet's increment of state {} is not its action in data \
                                 units",
                                benchmark.name, i.state
                            )));
                        }
                    }
                    Ok(ActionDimSpec {
                        name: d.name.clone(),
                        low: d.low,
                        high: d.high,
                        scale: d.scale,
                        offset: 0.0,
                        increments: moved.map(|i| state_units[i.state].name.clone()),
                    })
                })
                .collect::<Result<_>>()?,
            grid: env
                .actions()
                .iter()
                .map(|a| {
                    a.iter()
                        .zip(&action_units)
                        .map(|(v, u)| u.to_data_exact(*v))
                        .collect()
                })
                .collect(),
        };
        let r = env.reward();
        let reward = r
            .dims
            .iter()
            .zip(r.goal.iter().zip(&r.sigma))
            .map(|(&d, (&goal, &sigma))| {
                let u = &state_units[d];
                RewardTerm {
                    dim: u.name.clone(),
                    goal: u.to_data_exact(goal),
                    // A width is a difference of values: it converts without the offset.
                    width: DimUnits {
                        offset: 0.0,
                        ..u.clone()
                    }
                    .to_data_exact(sigma),
                }
            })
            .collect();
        let region = || {
            table.region.clone().ok_or_else(|| {
                FwpiError::Invalid(format!("{} has terminal states but no region", env.name()))
            })
        };
        let termination = match env.termination() {
            Termination::Never => TerminationSpec::Never,
            Termination::Goal => TerminationSpec::Goal { region: region()? },
            Termination::Absorbing { value } => TerminationSpec::Absorbing {
                value,
                region: region()?,
            },
        };
        let support = SupportSpec {
            design: benchmark.support.design.clone(),
            bounds: Some(
                benchmark
                    .support
                    .bounds_for(env)
                    .iter()
                    .zip(&state_units)
                    .map(|(&(lo, hi), u)| (u.to_data_exact(lo), u.to_data_exact(hi)))
                    .collect(),
            ),
        };
        Ok(Self {
            name: benchmark.name.to_string(),
            state,
            action,
            reward,
            termination,
            support: Some(support),
            derive: None,
            planner: benchmark.planner,
            learn: benchmark.learn.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// Every benchmark's spec gives its environment's numbers back bit for bit in model units.
    #[test]
    fn builtin_specs_give_the_benchmarks_numbers_back_exactly() {
        for name in BenchmarkName::ALL {
            for &planner in Planner::ALL {
                let benchmark = match planner {
                    Planner::Paper => Benchmark::paper(name),
                    Planner::Stable => Benchmark::paper(name).stable(),
                };
                let spec = ProblemSpec::of(&benchmark).unwrap();
                let text = serde_json::to_string_pretty(&spec).unwrap();
                let back: ProblemSpec = serde_json::from_str(&text).unwrap();
                assert_eq!(back, spec, "{name} {planner}: JSON round trip");
                let problem = back.check().unwrap();
                let fleet = benchmark.fleet().unwrap();
                let env = fleet.target();
                assert_eq!(
                    problem.actions(),
                    env.actions().as_slice(),
                    "{name} actions"
                );
                let r = env.reward();
                assert_eq!(
                    (
                        &problem.reward().dims,
                        &problem.reward().goal,
                        &problem.reward().sigma
                    ),
                    (&r.dims, &r.goal, &r.sigma),
                    "{name} reward"
                );
                assert_eq!(
                    problem.support_bounds(),
                    benchmark.support.bounds_for(env).as_slice(),
                    "{name} {planner} support box"
                );
                assert_eq!(problem.termination(), env.termination());
                assert_eq!(problem.layout(), &crate::model::StateLayout::of(env));
                // The terminal region agrees with the environment's on states around it.
                let mut rng = ChaCha8Rng::seed_from_u64(3);
                let bounds = env.support_bounds();
                for _ in 0..20_000 {
                    let s: Vec<f64> = bounds
                        .iter()
                        .map(|&(lo, hi)| lo + (hi - lo) * rng.random::<f64>())
                        .collect();
                    assert_eq!(problem.is_terminal(&s), env.is_terminal(&s), "{name} {s:?}");
                }
            }
        }
    }
}

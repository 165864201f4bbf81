//! Fleets of environments that differ in one physical parameter, and batch sampling.

use crate::cart_pole::CartPole;
use crate::env::Env;
use crate::error::{EnvError, Result};
use crate::mountain_car::MountainCar;
use crate::turbine_row::TurbineRow;
use crate::yaw_row::{YawRow, YawRowConfig};
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One recorded step `(s, a, s')` of a true dynamics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The state s.
    pub state: Vec<f64>,
    /// The action a (an element of the action grid).
    pub action: Vec<f64>,
    /// The next state s' = step(s, a).
    pub next_state: Vec<f64>,
}

/// `n` transition samples of `env`: for each, a state from [`Env::sample_state`] (uniform in
/// the sampling bounds), then an action uniform on the grid, then one true step.
///
/// Random draws per sample, in this order: the state's draws (by default one
/// `rng.random::<f64>()` per state dimension in dimension order; the turbine row draws its two
/// yaws only), then one `rng.random_range(0..actions.len())` for the action index. The same
/// generator state therefore always gives the same batch.
pub fn sample_batch(env: &dyn Env, n: usize, rng: &mut dyn rand::Rng) -> Result<Vec<Transition>> {
    let actions = env.actions();
    // Fallible: `n` comes from the caller's input, and a count too large for memory is an
    // error, not an abort.
    let mut batch = Vec::new();
    batch
        .try_reserve_exact(n)
        .map_err(|_| EnvError::BatchTooLarge {
            count: n,
            bytes: n as f64 * std::mem::size_of::<Transition>() as f64,
        })?;
    for _ in 0..n {
        let state = env.sample_state(rng);
        let action = actions[rng.random_range(0..actions.len())].clone();
        let next_state = env.step(&state, &action)?;
        batch.push(Transition {
            state,
            action,
            next_state,
        });
    }
    Ok(batch)
}

/// A fleet: environments of one kind, member 0 the target, with a sample count per member.
#[derive(Clone, Debug)]
pub struct Fleet {
    /// The fleet's name (`"mountain-car"`, `"cart-pole"`, `"wind-farm"`, `"sensitivity"`).
    pub name: String,
    /// The members; member 0 is the target.
    pub members: Vec<Arc<dyn Env>>,
    /// Number of transition samples per member, in member order.
    pub samples: Vec<usize>,
}

impl Fleet {
    /// A fleet from its parts; errors unless there is one sample count per member.
    pub fn new(name: &str, members: Vec<Arc<dyn Env>>, samples: Vec<usize>) -> Result<Self> {
        let fleet = Self {
            name: name.to_string(),
            members,
            samples,
        };
        fleet.check_counts()?;
        Ok(fleet)
    }

    fn check_counts(&self) -> Result<()> {
        if self.samples.len() != self.members.len() {
            return Err(EnvError::SampleCounts {
                fleet: self.name.clone(),
                members: self.members.len(),
                counts: self.samples.len(),
            });
        }
        Ok(())
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Whether the fleet has no members.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The target (member 0). Panics for an empty fleet.
    pub fn target(&self) -> &dyn Env {
        self.members[0].as_ref()
    }

    /// Member `k`, or an error if there is none.
    pub fn member(&self, k: usize) -> Result<&dyn Env> {
        self.members
            .get(k)
            .map(|m| m.as_ref())
            .ok_or_else(|| EnvError::MemberOutOfRange {
                fleet: self.name.clone(),
                member: k,
                members: self.members.len(),
            })
    }

    /// Total number of samples over all members.
    pub fn total_samples(&self) -> usize {
        self.samples.iter().sum()
    }

    /// One batch per member, in member order, member `k` of size `samples[k]`, all drawn from
    /// `rng` one after the other (see [`sample_batch`] for the draws).
    pub fn sample(&self, rng: &mut dyn rand::Rng) -> Result<Vec<Vec<Transition>>> {
        self.check_counts()?;
        self.members
            .iter()
            .zip(&self.samples)
            .map(|(m, &n)| sample_batch(m.as_ref(), n, rng))
            .collect()
    }
}

fn mountain_cars(powers: &[f64]) -> Vec<Arc<dyn Env>> {
    powers
        .iter()
        .map(|&power| Arc::new(MountainCar { power }) as Arc<dyn Env>)
        .collect()
}

/// The paper's mountain-car fleet: power 1.5e−3 (target), 1e−3 (source A), 1e−4 (source B);
/// 20 / 100 / 100 samples.
pub fn mountain_car_fleet() -> Fleet {
    Fleet {
        name: "mountain-car".into(),
        members: mountain_cars(&[1.5e-3, 1e-3, 1e-4]),
        samples: vec![20, 100, 100],
    }
}

/// The sensitivity study's mountain-car fleet (supplement, Appendix B): target 15e−4, source A
/// `source_a_power`, source B 1e−4; 20 / 100 / 100 samples. The study's levels are
/// `(5 + i)·1e−4`, i = 0..10. A negative or non-finite power is reported by `step`.
pub fn mountain_car_sensitivity_fleet(source_a_power: f64) -> Fleet {
    Fleet {
        name: "sensitivity".into(),
        members: mountain_cars(&[15e-4, source_a_power, 1e-4]),
        samples: vec![20, 100, 100],
    }
}

/// The paper's cart-pole fleet: pole mass 0.1 (target), 0.2 (source A), 0.5 (source B);
/// 5 / 50 / 50 samples.
pub fn cart_pole_fleet() -> Fleet {
    Fleet {
        name: "cart-pole".into(),
        members: [0.1, 0.2, 0.5]
            .iter()
            .map(|&pole_mass| Arc::new(CartPole { pole_mass }) as Arc<dyn Env>)
            .collect(),
        samples: vec![5, 50, 50],
    }
}

/// The paper's wind farm: eight two-turbine rows whose downstream efficiency is 1.0 (target),
/// 0.9 (members 1–3) and 0.8 (members 4–7); 50 samples each.
pub fn wind_farm_fleet() -> Fleet {
    let etas = [1.0, 0.9, 0.9, 0.9, 0.8, 0.8, 0.8, 0.8];
    Fleet {
        name: "wind-farm".into(),
        members: etas
            .iter()
            .map(|&eta| {
                Arc::new(TurbineRow::new(eta).expect("the paper's rows are valid")) as Arc<dyn Env>
            })
            .collect(),
        samples: vec![50; 8],
    }
}

/// The efficiencies of the rows of [`yaw_row_fleet`]: per member, the efficiency of every
/// turbine but the first (1.0 in the target, 0.9 in members 1–3, 0.8 in members 4–7), as the
/// paper's wind farm has it for its downstream turbine.
pub const YAW_ROW_DOWNSTREAM_EFFICIENCIES: [f64; 8] = [1.0, 0.9, 0.9, 0.9, 0.8, 0.8, 0.8, 0.8];

/// A fleet of eight rows of `turbines` turbines ([`YawRow`], the paper's site, 500 m apart):
/// the first turbine's efficiency is 1 in every row, every other turbine's is the member's
/// [`YAW_ROW_DOWNSTREAM_EFFICIENCIES`] entry (the target 1.0, three rows at 0.9, four at 0.8);
/// 50 samples each. With two turbines the members' efficiencies are the paper's wind farm's.
/// Errors for a number of turbines outside 2…8.
pub fn yaw_row_fleet(turbines: usize) -> Result<Fleet> {
    let members = YAW_ROW_DOWNSTREAM_EFFICIENCIES
        .iter()
        .map(|&eta| {
            let efficiencies = (0..turbines)
                .map(|i| if i == 0 { 1.0 } else { eta })
                .collect();
            YawRow::new(YawRowConfig::with_efficiencies(efficiencies))
                .map(|r| Arc::new(r) as Arc<dyn Env>)
        })
        .collect::<Result<Vec<_>>>()?;
    Fleet::new(&format!("yaw-row-{turbines}"), members, vec![50; 8])
}

/// The fleet called `name`: `"mountain-car"`, `"cart-pole"`, `"wind-farm"` or `"yaw-row-N"`
/// (N = 2…8, [`yaw_row_fleet`]).
pub fn fleet_by_name(name: &str) -> Result<Fleet> {
    match name {
        "mountain-car" => Ok(mountain_car_fleet()),
        "cart-pole" => Ok(cart_pole_fleet()),
        "wind-farm" => Ok(wind_farm_fleet()),
        other => match other.strip_prefix("yaw-row-").map(str::parse::<usize>) {
            Some(Ok(n)) if (YawRow::MIN_TURBINES..=YawRow::MAX_TURBINES).contains(&n) => {
                yaw_row_fleet(n)
            }
            _ => Err(EnvError::UnknownFleet(other.to_string())),
        },
    }
}

//! The target types: how a target learns its transition model.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{FwpiError, Result};

/// A regression model of a target's transitions: what [`crate::fit_dimension`],
/// [`crate::fit_regression`], `fwpi fit --model` and Python's `FleetGP.fit(model=…)` fit. Its
/// lowercase name is the serde name, [`Display`](fmt::Display) and [`FromStr`].
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantArray,
    strum::VariantNames,
)]
#[serde(rename_all = "lowercase")]
#[strum(
    serialize_all = "lowercase",
    parse_err_ty = FwpiError,
    parse_err_fn = unknown_model
)]
pub enum ModelKind {
    /// The target's own samples only (plain GP).
    Single,
    /// All samples pooled as one member (plain GP).
    Joint,
    /// The sparse fleet kernel over all samples (the paper's method).
    Fleet,
    /// The intrinsic coregionalization model over all samples (full rank unless
    /// `ModelConfig::icm_rank` says otherwise).
    Icm,
}

impl ModelKind {
    /// Every model, in declaration order.
    pub const ALL: &'static [ModelKind] = <ModelKind as strum::VariantArray>::VARIANTS;

    /// The lowercase name used in files, reports and on the command line.
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

fn unknown_model(name: &str) -> FwpiError {
    FwpiError::unknown_name("model", name, <ModelKind as strum::VariantNames>::VARIANTS)
}

/// How a target learns its transition model: a learned model ([`ModelKind`]), or the oracle,
/// its true dynamics. The oracle is a run's diagnostic, not a model: what fits a model takes a
/// [`ModelKind`], so it cannot be handed the oracle.
///
/// Its name ([`TargetType::name`]: `single`, `joint`, `fleet`, `icm`, `oracle`) is the one in
/// files, reports and on the command line: the serde name, [`Display`](fmt::Display) and
/// [`FromStr`] all use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TargetType {
    /// A model learned from the fleet's samples.
    Learned(ModelKind),
    /// No learning: the target's true dynamics as a zero-variance model. A diagnostic that
    /// isolates the value stage (GPRL with a perfect model).
    Oracle,
}

impl TargetType {
    /// Every target type: the learned models in [`ModelKind`]'s order, then the oracle.
    pub const ALL: [TargetType; 5] = [
        TargetType::Learned(ModelKind::Single),
        TargetType::Learned(ModelKind::Joint),
        TargetType::Learned(ModelKind::Fleet),
        TargetType::Learned(ModelKind::Icm),
        TargetType::Oracle,
    ];

    /// The lowercase name used in files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            TargetType::Learned(kind) => kind.name(),
            TargetType::Oracle => "oracle",
        }
    }
}

impl From<ModelKind> for TargetType {
    fn from(kind: ModelKind) -> Self {
        TargetType::Learned(kind)
    }
}

impl fmt::Display for TargetType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TargetType {
    type Err = FwpiError;

    /// Parses a name as [`TargetType::name`] writes it.
    fn from_str(s: &str) -> Result<Self> {
        TargetType::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                FwpiError::unknown_name("target type", s, &TargetType::ALL.map(|t| t.name()))
            })
    }
}

impl Serialize for TargetType {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for TargetType {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_back() {
        for t in TargetType::ALL {
            assert_eq!(t.name().parse::<TargetType>().unwrap(), t);
            assert_eq!(t.to_string(), t.name());
        }
        for &k in ModelKind::ALL {
            assert_eq!(k.name().parse::<ModelKind>().unwrap(), k);
            assert_eq!(TargetType::from(k).name(), k.name());
        }
        assert!("Fleet".parse::<TargetType>().is_err());
        assert!("".parse::<TargetType>().is_err());
        // The oracle is a target type, not a model: a fit cannot be asked for it.
        let err = "oracle".parse::<ModelKind>().unwrap_err().to_string();
        assert_eq!(
            err,
            r#"unknown model "oracle" (one of single, joint, fleet, icm)"#
        );
        let err = "fleat".parse::<TargetType>().unwrap_err().to_string();
        assert_eq!(
            err,
            r#"unknown target type "fleat" (one of single, joint, fleet, icm, oracle)"#
        );
    }

    #[test]
    fn serde_names_are_the_names() {
        for t in TargetType::ALL {
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("\"{}\"", t.name()));
            assert_eq!(serde_json::from_str::<TargetType>(&json).unwrap(), t);
        }
        for &k in ModelKind::ALL {
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{k}\""));
        }
        assert!(serde_json::from_str::<ModelKind>("\"oracle\"").is_err());
    }
}

//! The target types: how a target learns its transition model.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};

/// How a target learns its transition model.
///
/// Its name ([`TargetType::name`]) is the one in files, reports and on the command line: the
/// serde name, [`Display`](fmt::Display) and [`FromStr`] all use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetType {
    /// The target's own samples only (plain GP).
    Single,
    /// All samples pooled as one member (plain GP).
    Joint,
    /// The sparse fleet kernel over all samples (the paper's method).
    Fleet,
    /// The intrinsic coregionalization model over all samples (full rank unless
    /// `ModelConfig::icm_rank` says otherwise).
    Icm,
    /// No learning: the target's true dynamics as a zero-variance model. A diagnostic that
    /// isolates the value stage (GPRL with a perfect model).
    Oracle,
}

impl TargetType {
    /// Every target type, in declaration order.
    pub const ALL: [TargetType; 5] = [
        TargetType::Single,
        TargetType::Joint,
        TargetType::Fleet,
        TargetType::Icm,
        TargetType::Oracle,
    ];

    /// The lowercase name used in files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            TargetType::Single => "single",
            TargetType::Joint => "joint",
            TargetType::Fleet => "fleet",
            TargetType::Icm => "icm",
            TargetType::Oracle => "oracle",
        }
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
                FwpiError::Invalid(format!(
                    "unknown target type {s:?} (single, joint, fleet, icm, oracle)"
                ))
            })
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
        assert!("Fleet".parse::<TargetType>().is_err());
        assert!("".parse::<TargetType>().is_err());
    }

    #[test]
    fn serde_names_are_the_names() {
        for t in TargetType::ALL {
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("\"{}\"", t.name()));
            assert_eq!(serde_json::from_str::<TargetType>(&json).unwrap(), t);
        }
    }
}

//! One shard of a study: the runs numbered I, I + N, I + 2N, … of N shards.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{FwpiError, Result};

/// Shard `index` of `count` (0 ≤ index < count), checked when made: shards are numbered from 0,
/// as Slurm numbers the tasks of `--array=0-(N−1)`. Written and parsed as `I/N`.
///
/// ```
/// use fwpi::study::Shard;
/// let shard: Shard = "1/4".parse().unwrap();
/// assert_eq!((shard.index(), shard.count()), (1, 4));
/// assert!(shard.contains(5) && !shard.contains(6));
/// assert_eq!(shard.file_name("runs", "jsonl"), "runs.shard-1-of-4.jsonl");
/// assert!("5/2".parse::<Shard>().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// Shard `index` of `count`; an error unless 0 ≤ index < count.
    pub fn new(index: usize, count: usize) -> Result<Self> {
        if count == 0 {
            return Err(FwpiError::setting(
                "shard",
                format!("{index}/{count}: N (the number of shards) must be at least 1"),
            ));
        }
        if index >= count {
            return Err(FwpiError::setting(
                "shard",
                format!(
                    "{index}/{count}: I must be below N (shards are numbered 0 to {last}; a \
                     Slurm array for N shards is --array=0-{last})",
                    last = count - 1
                ),
            ));
        }
        Ok(Self { index, count })
    }

    /// I.
    pub fn index(self) -> usize {
        self.index
    }

    /// N.
    pub fn count(self) -> usize {
        self.count
    }

    /// Whether the computation numbered `run` (from 0) is this shard's. Round robin rather
    /// than contiguous blocks: the experiments differ in cost by a factor of a hundred, and
    /// dealing the runs out like cards gives every shard about the same mix, so the shards of
    /// an array finish at about the same time.
    pub fn contains(self, run: usize) -> bool {
        run % self.count == self.index
    }

    /// `STEM.shard-I-of-N.EXT`: the files a shard writes are its own.
    pub fn file_name(self, stem: &str, ext: &str) -> String {
        format!("{stem}.shard-{}-of-{}.{ext}", self.index, self.count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = FwpiError;

    /// `I/N` with 0 ≤ I < N.
    fn from_str(s: &str) -> Result<Self> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| FwpiError::setting("shard", format!("{s:?}: expected I/N, e.g. 0/4")))?;
        let number = |part: &str, what: &str| {
            part.trim().parse::<usize>().map_err(|_| {
                FwpiError::setting(
                    "shard",
                    format!("{s:?}: {what} {part:?} is not a whole number ≥ 0 (expected I/N)"),
                )
            })
        };
        Self::new(number(i, "I")?, number(n, "N")?)
    }
}

impl Serialize for Shard {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Shard {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_checked_and_written_as_they_are_parsed() {
        for (i, n) in [(0, 1), (0, 4), (3, 4), (9, 10)] {
            let shard = Shard::new(i, n).unwrap();
            assert_eq!(shard.to_string().parse::<Shard>().unwrap(), shard);
            let json = serde_json::to_string(&shard).unwrap();
            assert_eq!(json, format!("\"{i}/{n}\""));
            assert_eq!(serde_json::from_str::<Shard>(&json).unwrap(), shard);
        }
        for bad in ["5/2", "2/2", "0/0", "1", "a/2", "1/b", "-1/2", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad:?} accepted");
        }
        assert!(serde_json::from_str::<Shard>("\"4/2\"").is_err());
        let message = "3/2".parse::<Shard>().unwrap_err().to_string();
        assert!(message.contains("I must be below N"), "{message}");
    }

    #[test]
    fn the_shards_of_a_study_are_disjoint_and_cover_it() {
        for n in [1, 2, 3, 7] {
            for run in 0..50 {
                let owners = (0..n)
                    .filter(|&i| Shard::new(i, n).unwrap().contains(run))
                    .count();
                assert_eq!(owners, 1, "run {run} of {n} shards");
            }
        }
    }
}

//! Memory footprints of the sizes a user sets, checked before anything is allocated.
//!
//! Every setting that sizes a buffer (episodes × steps of data, an iCEM population, an
//! ensemble's layers, a GP's training rows) is turned into a [`Need`]: an overflow-checked
//! byte count that remembers the settings it came from. A [`Footprint`] adds the needs of one
//! run and refuses it with [`Error::Memory`] when the sum overflows or exceeds the memory this
//! machine has ([`total_memory`], Linux's `MemTotal`, read once). Where that is unknown only the
//! overflow check applies, and a big buffer's allocation can still fail: [`try_vec`] and
//! [`try_reserve`] turn that failure into the same error instead of an abort.
//!
//! The estimates are lower bounds of what must be held at once (a run refused could not have
//! finished), so a run that fits is never refused; they assume every episode runs its full
//! number of steps.
//!
//! # Example
//! ```
//! use rfx_core::memory::{Footprint, Need};
//!
//! let mut run = Footprint::default();
//! run.add(Need::count("episodes × steps", &[1_000_000_000, 200], "transitions", 56));
//! let err = run.check_against(Some(24 << 30)).unwrap_err().to_string();
//! assert_eq!(
//!     err,
//!     "episodes × steps = 1000000000 × 200 = 200000000000 transitions would need \
//!      10.2 TiB of memory; this machine has 24.0 GiB"
//! );
//! # Ok::<(), rfx_core::Error>(())
//! ```

use std::sync::OnceLock;

pub use crate::error::format_bytes;
use crate::error::{Error, Result};

/// An overflow-checked number of bytes and the settings it follows from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Need {
    /// The settings and values, e.g. `episodes × steps = 1000 × 200 = 200000 transitions`.
    pub setting: String,
    /// The bytes; `None` when the product overflows 64 bits.
    pub bytes: Option<u64>,
}

impl Need {
    /// `Π counts` items of `element` bytes each. `names` is the product's settings joined by
    /// ` × ` (e.g. `"episodes × steps"`), `unit` what one item is (`"transitions"`).
    pub fn count(names: &str, counts: &[usize], unit: &str, element: usize) -> Need {
        let items = product(counts);
        let values: Vec<String> = counts.iter().map(usize::to_string).collect();
        let setting = match (counts.len(), items) {
            (1, Some(n)) => format!("{names} = {n} {unit}"),
            (_, Some(n)) => format!("{names} = {} = {n} {unit}", values.join(" × ")),
            (_, None) => format!("{names} = {} {unit}", values.join(" × ")),
        };
        Need {
            setting,
            bytes: items.and_then(|n| n.checked_mul(element as u64)),
        }
    }

    /// `bytes` bytes described by `setting` (a size already computed elsewhere).
    pub fn bytes(setting: impl Into<String>, bytes: Option<u64>) -> Need {
        Need {
            setting: setting.into(),
            bytes,
        }
    }

    /// This need alone, checked against the machine's memory.
    pub fn check(self) -> Result<()> {
        let mut f = Footprint::default();
        f.add(self);
        f.check()
    }
}

/// The product of `counts`, `None` on overflow.
pub fn product(counts: &[usize]) -> Option<u64> {
    counts
        .iter()
        .try_fold(1u64, |acc, &c| acc.checked_mul(c as u64))
}

/// The needs of one run (or one model, one planner), checked together.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Footprint {
    needs: Vec<Need>,
}

impl Footprint {
    /// Adds a need.
    pub fn add(&mut self, need: Need) -> &mut Self {
        self.needs.push(need);
        self
    }

    /// Adds every need of another footprint.
    pub fn extend(&mut self, other: Footprint) -> &mut Self {
        self.needs.extend(other.needs);
        self
    }

    /// The needs added so far.
    pub fn needs(&self) -> &[Need] {
        &self.needs
    }

    /// The total in bytes, `None` on overflow.
    pub fn total(&self) -> Option<u64> {
        self.needs
            .iter()
            .try_fold(0u64, |acc, n| acc.checked_add(n.bytes?))
    }

    /// Refuses the sum when it overflows or exceeds [`total_memory`].
    pub fn check(&self) -> Result<()> {
        self.check_against(total_memory())
    }

    /// Refuses the sum when it overflows or exceeds `available` bytes (`None`: unknown, only
    /// overflow is refused). The error names the largest need (an overflowing one first).
    pub fn check_against(&self, available: Option<u64>) -> Result<()> {
        let total = self.total();
        let fits = match (total, available) {
            (None, _) => false,
            (Some(t), Some(a)) => t <= a,
            (Some(_), None) => true,
        };
        if fits {
            return Ok(());
        }
        let largest = self
            .needs
            .iter()
            .max_by_key(|n| n.bytes.map_or(u128::MAX, u128::from));
        Err(Error::Memory {
            setting: largest.map_or_else(|| "the run".to_string(), |n| n.setting.clone()),
            bytes: total,
            available,
        })
    }
}

/// The physical memory of this machine in bytes (Linux: `MemTotal` of `/proc/meminfo`, read
/// once); `None` where it is unknown.
pub fn total_memory() -> Option<u64> {
    static TOTAL: OnceLock<Option<u64>> = OnceLock::new();
    *TOTAL.get_or_init(|| {
        std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|text| parse_meminfo(&text))
    })
}

/// `MemTotal` in bytes from the text of `/proc/meminfo`.
pub fn parse_meminfo(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut words = line["MemTotal:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    let unit = match words.next() {
        Some("kB") => 1024,
        None => 1,
        Some(_) => return None,
    };
    value.checked_mul(unit)
}

/// A vector of `len` copies of `value`, reserved fallibly: an allocation that fails is an
/// [`Error::Memory`] naming `setting` instead of an abort.
pub fn try_vec<T: Clone>(setting: impl FnOnce() -> String, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = Vec::new();
    try_reserve(&mut v, len, setting)?;
    v.resize(len, value);
    Ok(v)
}

/// Reserves room for `additional` more elements in `v` (exactly), mapping a failed or
/// overflowing allocation to an [`Error::Memory`] naming `setting`.
pub fn try_reserve<T>(
    v: &mut Vec<T>,
    additional: usize,
    setting: impl FnOnce() -> String,
) -> Result<()> {
    v.try_reserve_exact(additional).map_err(|_| Error::Memory {
        setting: setting(),
        bytes: (additional as u64).checked_mul(std::mem::size_of::<T>() as u64),
        available: total_memory(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::memory_message as message;

    #[test]
    fn products_are_checked_and_describe_their_settings() {
        let n = Need::count("episodes × steps", &[1000, 200], "transitions", 56);
        assert_eq!(
            n.setting,
            "episodes × steps = 1000 × 200 = 200000 transitions"
        );
        assert_eq!(n.bytes, Some(200_000 * 56));
        let huge = Need::count("a × b", &[usize::MAX, 3], "values", 1);
        assert_eq!(huge.bytes, None);
        assert_eq!(huge.setting, format!("a × b = {} × 3 values", usize::MAX));
        // The item count fits, the bytes do not.
        assert_eq!(Need::count("a", &[1 << 62], "values", 8).bytes, None);
        assert_eq!(Need::count("a", &[7], "values", 8).setting, "a = 7 values");
    }

    #[test]
    fn a_footprint_refuses_overflow_and_more_than_is_available() {
        let mut f = Footprint::default();
        f.add(Need::count("small", &[10], "values", 8));
        f.add(Need::count("big", &[1000], "values", 8));
        assert_eq!(f.total(), Some(8080));
        f.check_against(Some(8080)).unwrap();
        f.check_against(None).unwrap();
        match f.check_against(Some(8079)).unwrap_err() {
            Error::Memory {
                setting,
                bytes,
                available,
            } => {
                assert_eq!(setting, "big = 1000 values");
                assert_eq!(bytes, Some(8080));
                assert_eq!(available, Some(8079));
            }
            other => panic!("{other}"),
        }
        f.add(Need::count("overflowing", &[usize::MAX, 2], "values", 8));
        let err = f.check_against(None).unwrap_err().to_string();
        assert!(err.starts_with("overflowing = "), "{err}");
        assert!(err.contains("more than 16 EiB"), "{err}");
        // Two needs each in range whose sum overflows.
        let mut g = Footprint::default();
        g.add(Need::bytes("x", Some(u64::MAX)));
        g.add(Need::bytes("y", Some(1)));
        assert!(g.check_against(None).is_err());
    }

    #[test]
    fn messages_say_what_is_needed_and_what_there_is() {
        let e = Error::Memory {
            setting: "episodes × steps = 1000000000 × 200 = 200000000000 transitions".into(),
            bytes: Some(16_384_000_000_000),
            available: Some(24 << 30),
        };
        assert_eq!(
            e.to_string(),
            "episodes × steps = 1000000000 × 200 = 200000000000 transitions would need \
             14.9 TiB of memory; this machine has 24.0 GiB"
        );
        let failed = message("x", Some(2048), Some(1 << 30));
        assert_eq!(
            failed,
            "x would need 2.0 KiB of memory; its allocation failed (this machine has 1.0 GiB)"
        );
        assert_eq!(
            message("x", Some(100), None),
            "x would need 100 B of memory; the allocation failed"
        );
        assert_eq!(format_bytes(1023), "1023 B");
        assert_eq!(format_bytes(u64::MAX), "16.0 EiB");
    }

    #[test]
    fn meminfo_is_parsed_in_bytes() {
        let text = "MemTotal:       24683536 kB\nMemFree:         1000 kB\n";
        assert_eq!(parse_meminfo(text), Some(24_683_536 * 1024));
        assert_eq!(parse_meminfo("MemFree: 5 kB\n"), None);
        assert_eq!(parse_meminfo("MemTotal: lots kB\n"), None);
        if cfg!(target_os = "linux") {
            assert!(total_memory().is_some_and(|m| m > 0));
        }
    }

    #[test]
    fn a_failed_allocation_is_an_error_not_an_abort() {
        let err = try_vec(|| "test buffer".into(), usize::MAX / 2, 0u64).unwrap_err();
        assert!(matches!(err, Error::Memory { .. }), "{err}");
        assert!(
            err.to_string().starts_with("test buffer would need"),
            "{err}"
        );
        assert_eq!(try_vec(|| "ok".into(), 3, 1.5).unwrap(), vec![1.5; 3]);
    }
}

//! Which beams are missing: the 14 partial patterns plus "all measured" and
//! "none measured", with stable names used in model file names.

use std::fmt;

/// Number of beams of a Janus DVL.
pub const BEAMS: usize = 4;

/// A set of missing beams, stored as a bitmask (bit `i` set = beam `i+1` missing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pattern(u8);

impl Pattern {
    /// Every beam measured.
    pub const ALL_MEASURED: Pattern = Pattern(0);
    /// No beam measured.
    pub const NONE_MEASURED: Pattern = Pattern(0b1111);

    /// Builds a pattern from 0-based indices of the missing beams (out-of-range ignored).
    pub fn from_missing(missing: &[usize]) -> Pattern {
        let mut m = 0u8;
        for &i in missing {
            if i < BEAMS {
                m |= 1 << i;
            }
        }
        Pattern(m)
    }

    /// Builds a pattern from a per-beam "measured" flag.
    pub fn from_measured(measured: &[bool; BEAMS]) -> Pattern {
        let mut m = 0u8;
        for (i, ok) in measured.iter().enumerate() {
            if !ok {
                m |= 1 << i;
            }
        }
        Pattern(m)
    }

    /// The raw bitmask (bit i = beam i+1 missing).
    pub fn bits(self) -> u8 {
        self.0
    }

    /// Builds from a bitmask; `None` when bits above the fourth are set.
    pub fn from_bits(bits: u8) -> Option<Pattern> {
        (bits < 16).then_some(Pattern(bits))
    }

    /// True when beam `i` (0-based) is missing.
    pub fn is_missing(self, i: usize) -> bool {
        i < BEAMS && self.0 & (1 << i) != 0
    }

    /// 0-based indices of the measured beams, ascending.
    pub fn measured_beams(self) -> impl Iterator<Item = usize> {
        (0..BEAMS).filter(move |&i| !self.is_missing(i))
    }

    /// 0-based indices of the missing beams, ascending.
    pub fn missing_beams(self) -> impl Iterator<Item = usize> {
        (0..BEAMS).filter(move |&i| self.is_missing(i))
    }

    /// Number of missing beams.
    pub fn missing_count(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Number of measured beams.
    pub fn measured_count(self) -> usize {
        BEAMS - self.missing_count()
    }

    /// True for the 14 patterns with 1–3 beams missing.
    pub fn is_partial(self) -> bool {
        (1..=3).contains(&self.missing_count())
    }

    /// The 14 partial patterns ordered by missing count, then beams (sorted
    /// once, on first use: the engine walks them on every full ping).
    pub fn partial() -> [Pattern; 14] {
        static PARTIAL: std::sync::OnceLock<[Pattern; 14]> = std::sync::OnceLock::new();
        *PARTIAL.get_or_init(|| {
            let mut v: Vec<Pattern> = (1u8..15).map(Pattern).collect();
            v.sort_by_key(|p| (p.missing_count(), p.missing_beams().collect::<Vec<_>>()));
            let mut sorted = [Pattern::ALL_MEASURED; 14];
            sorted.copy_from_slice(&v);
            sorted
        })
    }

    /// All 16 patterns: all measured, the 14 partial ones, none measured.
    pub fn all() -> Vec<Pattern> {
        let mut v = vec![Pattern::ALL_MEASURED];
        v.extend(Pattern::partial());
        v.push(Pattern::NONE_MEASURED);
        v
    }

    /// Stable name used in model file names: `m` followed by the 1-based missing
    /// beams (`m12` = beams 1 and 2 missing); `full` and `none` for the extremes.
    pub fn name(self) -> String {
        match self {
            Pattern::ALL_MEASURED => "full".to_string(),
            Pattern::NONE_MEASURED => "none".to_string(),
            p => {
                let mut s = String::from("m");
                for i in p.missing_beams() {
                    s.push(char::from(b'1' + i as u8));
                }
                s
            }
        }
    }

    /// Parses a [`Pattern::name`] or a comma list of 1-based missing beams (`"1,2"`).
    pub fn parse(s: &str) -> Option<Pattern> {
        let s = s.trim();
        match s {
            "full" | "" => return Some(Pattern::ALL_MEASURED),
            "none" => return Some(Pattern::NONE_MEASURED),
            _ => {}
        }
        let digits: Vec<&str> = if let Some(rest) = s.strip_prefix('m') {
            rest.split("").filter(|d| !d.is_empty()).collect()
        } else {
            s.split(',').map(str::trim).collect()
        };
        let mut bits = 0u8;
        for d in digits {
            let n: usize = d.parse().ok()?;
            if !(1..=BEAMS).contains(&n) || bits & (1 << (n - 1)) != 0 {
                return None;
            }
            bits |= 1 << (n - 1);
        }
        Some(Pattern(bits))
    }

    /// The missing beams as a 1-based comma list (`"1,2"`), as in `eval --json`.
    pub fn missing_list(self) -> String {
        self.missing_beams().map(|i| (i + 1).to_string()).collect::<Vec<_>>().join(",")
    }
}

impl fmt::Display for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn there_are_fourteen_partial_patterns_4_6_4() {
        let p = Pattern::partial();
        assert_eq!(p.len(), 14);
        let counts: Vec<usize> = (1..=3).map(|k| p.iter().filter(|x| x.missing_count() == k).count()).collect();
        assert_eq!(counts, vec![4, 6, 4]);
        assert_eq!(Pattern::all().len(), 16);
    }

    #[test]
    fn every_pattern_name_round_trips_and_is_unique() {
        let mut names = std::collections::HashSet::new();
        for p in Pattern::all() {
            assert_eq!(Pattern::parse(&p.name()), Some(p));
            if p.is_partial() {
                assert_eq!(Pattern::parse(&p.missing_list()), Some(p));
            }
            assert!(names.insert(p.name()));
        }
        assert_eq!(Pattern::from_missing(&[0, 1]).name(), "m12");
        assert_eq!(Pattern::from_missing(&[0, 1]).missing_list(), "1,2");
    }

    #[test]
    fn parse_rejects_bad_beams_and_duplicates() {
        assert_eq!(Pattern::parse("m15"), None);
        assert_eq!(Pattern::parse("1,1"), None);
        assert_eq!(Pattern::parse("x"), None);
        assert_eq!(Pattern::from_bits(16), None);
    }

    #[test]
    fn measured_and_missing_partition_the_beams() {
        for p in Pattern::all() {
            let mut all: Vec<usize> = p.measured_beams().chain(p.missing_beams()).collect();
            all.sort();
            assert_eq!(all, vec![0, 1, 2, 3]);
            assert_eq!(Pattern::from_measured(&[!p.is_missing(0), !p.is_missing(1), !p.is_missing(2), !p.is_missing(3)]), p);
        }
    }
}

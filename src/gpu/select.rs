//! Several adapters in one process: which adapters `--adapters` / `gpu.adapters` picks, and
//! one context (its own instance, device and queue) for each pick.
//!
//! The syntax (the same in the configuration and on the command line):
//! - `all`: every adapter the policy allows, on the best adapter's backend (a card wgpu lists
//!   under two backends counts once); software adapters only when no hardware one exists
//!   (they run on the CPU's cores, which the host side needs too);
//! - `N` (a whole number): the N best of those, ranked as [`GpuContext::new`] ranks them
//!   (`1`, the default, is [`GpuContext::new`]'s choice);
//! - `A,B,...`: these adapters, in this order, each an index into the list `info` prints
//!   (`#I` also picks one alone) or a case-insensitive part of one adapter's name; an adapter
//!   may be listed more than once (each entry gets a context of its own).
//!
//! `QUADTUNE_ADAPTER` filters `all` and `N` by name; a list names its adapters itself.

use super::context::{
    enumerate_adapters, is_software, new_instance, rank, AdapterPolicy, AdapterSummary,
    ContextError, GpuContext, ADAPTER_ENV,
};
use crate::field::FieldError;

/// One entry of an adapter list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdapterRef {
    /// The adapter's position in wgpu's enumeration (the numbers `info` prints).
    Index(usize),
    /// A case-insensitive part of exactly one adapter's name.
    Name(String),
}

/// Which adapters the GPU evaluator runs on (`gpu.adapters`, `--adapters`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdapterSelection {
    /// Every adapter the policy allows (see the module's documentation).
    All,
    /// The N best adapters (N >= 1).
    Count(usize),
    /// These adapters, in this order (at least one entry).
    List(Vec<AdapterRef>),
}

impl Default for AdapterSelection {
    /// One adapter, the best the policy allows.
    fn default() -> Self {
        AdapterSelection::Count(1)
    }
}

/// What `gpu.adapters` accepts, for messages.
pub const ADAPTERS_SYNTAX: &str = "\"all\", a count N >= 1, or a comma-separated list of \
     adapter indices (as `quadtune-gpu info` numbers them; \"#I\" for one alone) and name parts, \
     e.g. \"0,1\" or \"nvidia,amd\"";

impl AdapterSelection {
    /// Whether this is the default: one adapter, the best the policy allows.
    pub fn is_single_best(&self) -> bool {
        *self == AdapterSelection::Count(1)
    }

    /// Checks the selection (a count of at least 1, a non-empty list without empty names).
    pub fn validate(&self) -> Result<(), FieldError> {
        let bad = |why: &str| {
            Err(FieldError(format!(
                "gpu.adapters = {:?}: {why} (allowed: {ADAPTERS_SYNTAX})",
                self.to_string()
            )))
        };
        match self {
            AdapterSelection::All => Ok(()),
            AdapterSelection::Count(0) => {
                bad("the count must be at least 1; \"#0\" picks adapter 0 alone")
            }
            AdapterSelection::Count(_) => Ok(()),
            AdapterSelection::List(l) if l.is_empty() => bad("the list is empty"),
            AdapterSelection::List(l) => {
                if l.iter()
                    .any(|r| matches!(r, AdapterRef::Name(n) if n.trim().is_empty()))
                {
                    bad("an entry is empty")
                } else {
                    Ok(())
                }
            }
        }
    }

    /// The indices (into `adapters`, wgpu's enumeration) this selection picks under `policy`;
    /// `filter` is `QUADTUNE_ADAPTER`'s value (applies to `all` and `N`).
    pub fn resolve(
        &self,
        adapters: &[wgpu::AdapterInfo],
        policy: AdapterPolicy,
        filter: Option<&str>,
    ) -> Result<Vec<usize>, SelectError> {
        self.validate().map_err(SelectError::Invalid)?;
        let found = || adapters.iter().map(AdapterSummary::of).collect::<Vec<_>>();
        match self {
            AdapterSelection::All | AdapterSelection::Count(_) => {
                let mut ranked: Vec<usize> = (0..adapters.len())
                    .filter(|&i| {
                        let info = &adapters[i];
                        let name_ok = filter
                            .is_none_or(|f| info.name.to_lowercase().contains(&f.to_lowercase()));
                        name_ok && (policy == AdapterPolicy::Any || !is_software(info))
                    })
                    .collect();
                // Stable: among equals, wgpu's order (as GpuContext::new's min_by_key).
                ranked.sort_by_key(|&i| rank(&adapters[i]));
                let Some(&best) = ranked.first() else {
                    return Err(SelectError::Context(ContextError::NoAdapter {
                        found: found(),
                        policy,
                        filter: filter.map(str::to_string),
                    }));
                };
                let backend = adapters[best].backend;
                let hardware = !is_software(&adapters[best]);
                ranked.retain(|&i| {
                    adapters[i].backend == backend && (!hardware || !is_software(&adapters[i]))
                });
                if let AdapterSelection::Count(n) = *self {
                    if ranked.len() < n {
                        return Err(SelectError::TooFew {
                            asked: n,
                            available: ranked
                                .iter()
                                .map(|&i| (i, AdapterSummary::of(&adapters[i])))
                                .collect(),
                        });
                    }
                    ranked.truncate(n);
                }
                Ok(ranked)
            }
            AdapterSelection::List(entries) => entries
                .iter()
                .map(|e| {
                    let i = match e {
                        AdapterRef::Index(i) if *i < adapters.len() => *i,
                        AdapterRef::Index(i) => {
                            return Err(SelectError::NoSuchIndex {
                                index: *i,
                                found: found(),
                            })
                        }
                        AdapterRef::Name(n) => {
                            let needle = n.trim().to_lowercase();
                            let hits: Vec<usize> = (0..adapters.len())
                                .filter(|&i| adapters[i].name.to_lowercase().contains(&needle))
                                .collect();
                            match hits[..] {
                                [i] => i,
                                [] => {
                                    return Err(SelectError::NoSuchName {
                                        name: n.clone(),
                                        found: found(),
                                    })
                                }
                                _ => {
                                    return Err(SelectError::AmbiguousName {
                                        name: n.clone(),
                                        matches: hits
                                            .iter()
                                            .map(|&i| (i, AdapterSummary::of(&adapters[i])))
                                            .collect(),
                                    })
                                }
                            }
                        }
                    };
                    if policy == AdapterPolicy::HardwareOnly && is_software(&adapters[i]) {
                        return Err(SelectError::Software {
                            index: i,
                            adapter: Box::new(AdapterSummary::of(&adapters[i])),
                        });
                    }
                    Ok(i)
                })
                .collect(),
        }
    }
}

impl std::str::FromStr for AdapterSelection {
    type Err = FieldError;

    fn from_str(s: &str) -> Result<Self, FieldError> {
        let t = s.trim();
        let bad = |why: &str| {
            FieldError(format!(
                "gpu.adapters = {s:?}: {why} (allowed: {ADAPTERS_SYNTAX})"
            ))
        };
        if t.is_empty() {
            return Err(bad("empty"));
        }
        if t.eq_ignore_ascii_case("all") {
            return Ok(AdapterSelection::All);
        }
        let sel = if !t.contains(',') && t.chars().all(|c| c.is_ascii_digit()) {
            AdapterSelection::Count(t.parse().map_err(|_| bad("the count is too large"))?)
        } else {
            let index = |digits: &str| {
                digits
                    .parse::<usize>()
                    .map(AdapterRef::Index)
                    .map_err(|_| bad(&format!("{digits:?} is not an adapter index")))
            };
            let entries = t
                .split(',')
                .map(|e| {
                    let e = e.trim();
                    if e.is_empty() {
                        Err(bad("an entry is empty"))
                    } else if let Some(digits) = e.strip_prefix('#') {
                        index(digits.trim())
                    } else if e.chars().all(|c| c.is_ascii_digit()) {
                        index(e)
                    } else {
                        Ok(AdapterRef::Name(e.to_string()))
                    }
                })
                .collect::<Result<Vec<_>, _>>()?;
            AdapterSelection::List(entries)
        };
        sel.validate()?;
        Ok(sel)
    }
}

impl std::fmt::Display for AdapterSelection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AdapterSelection::All => write!(f, "all"),
            AdapterSelection::Count(n) => write!(f, "{n}"),
            AdapterSelection::List(l) => {
                let alone = l.len() == 1;
                let parts: Vec<String> = l
                    .iter()
                    .map(|r| match r {
                        AdapterRef::Index(i) if alone => format!("#{i}"),
                        AdapterRef::Index(i) => i.to_string(),
                        AdapterRef::Name(n) => n.clone(),
                    })
                    .collect();
                write!(f, "{}", parts.join(","))
            }
        }
    }
}

impl serde::Serialize for AdapterSelection {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            AdapterSelection::Count(n) => s.serialize_u64(*n as u64),
            other => s.serialize_str(&other.to_string()),
        }
    }
}

impl<'de> serde::Deserialize<'de> for AdapterSelection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = AdapterSelection;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "gpu.adapters as {ADAPTERS_SYNTAX}")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                self.visit_str(&v.to_string())
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                if v < 0 {
                    return Err(E::custom(format!(
                        "gpu.adapters = {v}: the count must be at least 1 (allowed: \
                         {ADAPTERS_SYNTAX})"
                    )));
                }
                self.visit_u64(v as u64)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                v.parse().map_err(|e: FieldError| E::custom(e.0))
            }
        }
        d.deserialize_any(V)
    }
}

/// Why a selection could not be honoured.
#[derive(Debug, thiserror::Error)]
pub enum SelectError {
    /// The selection itself is malformed.
    #[error(transparent)]
    Invalid(FieldError),
    #[error(
        "gpu.adapters: {asked} adapters asked for, {} usable: {}",
        available.len(), list(available)
    )]
    TooFew {
        asked: usize,
        available: Vec<(usize, AdapterSummary)>,
    },
    #[error(
        "gpu.adapters: there is no adapter {index}; wgpu found {}",
        numbered(found)
    )]
    NoSuchIndex {
        index: usize,
        found: Vec<AdapterSummary>,
    },
    #[error(
        "gpu.adapters: no adapter's name contains {name:?}; wgpu found {}",
        numbered(found)
    )]
    NoSuchName {
        name: String,
        found: Vec<AdapterSummary>,
    },
    #[error(
        "gpu.adapters: {name:?} names {} adapters ({}); pick them by index",
        matches.len(), list(matches)
    )]
    AmbiguousName {
        name: String,
        matches: Vec<(usize, AdapterSummary)>,
    },
    #[error(
        "gpu.adapters: adapter {index} ({adapter}) is a software adapter, and --backend auto \
         takes hardware adapters only (--backend gpu takes it)"
    )]
    Software {
        index: usize,
        adapter: Box<AdapterSummary>,
    },
    /// No adapter at all, or a device that would not open.
    #[error(transparent)]
    Context(#[from] ContextError),
}

impl SelectError {
    /// Whether the selection is at fault (every variant but a missing adapter or device).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, SelectError::Context(_))
    }
}

fn list(a: &[(usize, AdapterSummary)]) -> String {
    if a.is_empty() {
        return "none".into();
    }
    a.iter()
        .map(|(i, s)| format!("[{i}] {s}"))
        .collect::<Vec<_>>()
        .join("; ")
}

fn numbered(found: &[AdapterSummary]) -> String {
    if found.is_empty() {
        return "none".into();
    }
    let l: Vec<(usize, AdapterSummary)> = found.iter().cloned().enumerate().collect();
    format!("{}: {}", found.len(), list(&l))
}

/// A context on one chosen adapter.
#[derive(Debug)]
pub struct ChosenAdapter {
    /// The adapter's index in wgpu's enumeration (as `info` numbers it).
    pub index: usize,
    pub context: GpuContext,
}

impl ChosenAdapter {
    /// "adapter I (name)", the words the split evaluator names a part by.
    pub fn label(&self) -> String {
        format!("adapter {} ({})", self.index, self.context.summary.name)
    }
}

/// Opens one context per adapter the selection picks (each on an instance of its own, so the
/// same adapter listed twice gets two devices and two queues).
pub fn open_adapters(
    selection: &AdapterSelection,
    policy: AdapterPolicy,
) -> Result<Vec<ChosenAdapter>, SelectError> {
    let filter = std::env::var(ADAPTER_ENV).ok().filter(|s| !s.is_empty());
    let infos: Vec<wgpu::AdapterInfo> = enumerate_adapters(&new_instance())
        .iter()
        .map(|a| a.get_info())
        .collect();
    let picks = selection.resolve(&infos, policy, filter.as_deref())?;
    let mut out = Vec::with_capacity(picks.len());
    for index in picks {
        let instance = new_instance();
        let adapter = enumerate_adapters(&instance)
            .into_iter()
            .nth(index)
            .filter(|a| a.get_info().name == infos[index].name)
            .ok_or_else(|| SelectError::NoSuchIndex {
                index,
                found: infos.iter().map(AdapterSummary::of).collect(),
            })?;
        out.push(ChosenAdapter {
            index,
            context: GpuContext::open(instance, adapter)?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<AdapterSelection, FieldError> {
        s.parse()
    }

    #[test]
    fn parses_all_counts_and_lists() {
        assert_eq!(parse("all").unwrap(), AdapterSelection::All);
        assert_eq!(parse(" ALL ").unwrap(), AdapterSelection::All);
        assert_eq!(parse("3").unwrap(), AdapterSelection::Count(3));
        assert_eq!(
            parse("0,0").unwrap(),
            AdapterSelection::List(vec![AdapterRef::Index(0), AdapterRef::Index(0)])
        );
        assert_eq!(
            parse("#2").unwrap(),
            AdapterSelection::List(vec![AdapterRef::Index(2)])
        );
        assert_eq!(
            parse("nvidia, #1").unwrap(),
            AdapterSelection::List(vec![
                AdapterRef::Name("nvidia".into()),
                AdapterRef::Index(1)
            ])
        );
        assert_eq!(
            parse("llvmpipe").unwrap(),
            AdapterSelection::List(vec![AdapterRef::Name("llvmpipe".into())])
        );
    }

    #[test]
    fn display_reads_back_the_same() {
        for s in ["all", "2", "0,0", "#1", "nvidia,1", "amd"] {
            let a = parse(s).unwrap();
            assert_eq!(a.to_string(), s);
            assert_eq!(parse(&a.to_string()).unwrap(), a);
        }
    }

    #[test]
    fn rejects_bad_selections_naming_the_field() {
        for s in ["", "0", "1,", ",1", "#x", "1,,2", "99999999999999999999999"] {
            let e = parse(s).unwrap_err().0;
            assert!(e.contains("gpu.adapters"), "{s:?}: {e}");
            assert!(e.contains("allowed:"), "{s:?}: {e}");
        }
        assert!(AdapterSelection::Count(0).validate().is_err());
        assert!(AdapterSelection::List(vec![]).validate().is_err());
    }

    #[test]
    fn the_default_is_one_adapter() {
        assert!(AdapterSelection::default().is_single_best());
        assert!(!AdapterSelection::All.is_single_best());
    }
}

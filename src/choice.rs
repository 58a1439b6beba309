//! Enums chosen by name in configuration files and on the command line.
//!
//! The names are the TOML spellings (serde's lowercase renames); the command line offers the
//! same names, so `--backend cpu` and `tune.backend = "cpu"` read alike.

/// A value picked by name from a closed list.
pub trait Choice: Copy + PartialEq + Send + Sync + 'static {
    /// What the value is, in messages ("backend", "scenario", ...).
    const WHAT: &'static str;
    /// Every value, in declaration order.
    const ALL: &'static [Self];

    /// The value's name.
    fn name(self) -> &'static str;

    /// The value of a name, or an error listing the allowed names.
    fn from_name(name: &str) -> Result<Self, UnknownChoice> {
        Self::ALL
            .iter()
            .copied()
            .find(|c| c.name() == name)
            .ok_or_else(|| UnknownChoice {
                what: Self::WHAT,
                given: name.to_string(),
                allowed: Self::ALL.iter().map(|c| c.name()).collect(),
            })
    }
}

/// A name that is not one of a [`Choice`]'s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {given:?} (allowed: {})", allowed.join(", "))]
pub struct UnknownChoice {
    pub what: &'static str,
    pub given: String,
    pub allowed: Vec<&'static str>,
}

/// Implements [`Choice`], an inherent `name`, `Display` and `FromStr` for a fieldless enum
/// from one list of `Variant => "name"` pairs (the match keeps the list complete).
macro_rules! choice {
    ($t:ident, $what:literal, { $($v:ident => $n:literal),+ $(,)? }) => {
        impl $t {
            /// The name configuration files and the command line use.
            pub fn name(self) -> &'static str {
                match self {
                    $($t::$v => $n),+
                }
            }
        }
        impl $crate::choice::Choice for $t {
            const WHAT: &'static str = $what;
            const ALL: &'static [Self] = &[$($t::$v),+];
            fn name(self) -> &'static str {
                $t::name(self)
            }
        }
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str($t::name(*self))
            }
        }
        impl std::str::FromStr for $t {
            type Err = $crate::choice::UnknownChoice;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                <$t as $crate::choice::Choice>::from_name(s)
            }
        }
    };
}
pub(crate) use choice;

#[cfg(test)]
mod tests {
    use super::Choice;
    use crate::config::tune_section::{
        CrossoverKind, MutationKind, Objective, OptimizerKind, TargetController,
    };
    use crate::evaluator::Backend;
    use crate::model::scenario::Scenario;

    /// Every name reads back to its value, and is the one serde writes in TOML.
    fn names_match_serde<T: Choice + serde::Serialize + std::fmt::Debug>() {
        for &c in T::ALL {
            assert_eq!(T::from_name(c.name()), Ok(c));
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()), "{c:?}");
        }
        let e = T::from_name("no-such-name").unwrap_err();
        assert!(e.to_string().contains(T::ALL[0].name()), "{e}");
    }

    #[test]
    fn every_choice_spells_its_values_as_toml_does() {
        names_match_serde::<Backend>();
        names_match_serde::<Scenario>();
        names_match_serde::<TargetController>();
        names_match_serde::<OptimizerKind>();
        names_match_serde::<CrossoverKind>();
        names_match_serde::<MutationKind>();
        names_match_serde::<Objective>();
        names_match_serde::<crate::instances::aggregate::Aggregate>();
        names_match_serde::<crate::sim::physics::AltitudeSign>();
        names_match_serde::<crate::sim::physics::OuterMixing>();
        names_match_serde::<crate::sim::physics::OuterThrust>();
        names_match_serde::<crate::sim::physics::Derivative>();
        names_match_serde::<crate::sim::physics::RateSource>();
        names_match_serde::<crate::sim::physics::ControlUpdate>();
    }
}

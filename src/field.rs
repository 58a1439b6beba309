//! The error of a value out of its allowed range, shared by every part of the configuration
//! that checks itself: the physics and cost sections ([`crate::sim`]), the scenario instances
//! and sets ([`crate::instances`]), and the configuration that wraps them
//! ([`crate::config::ConfigError`]).

/// A field outside its allowed range (or fields that do not go together): the message names
/// the field, its value and the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct FieldError(pub String);

impl From<String> for FieldError {
    fn from(message: String) -> Self {
        FieldError(message)
    }
}

impl From<&str> for FieldError {
    fn from(message: &str) -> Self {
        FieldError(message.to_string())
    }
}

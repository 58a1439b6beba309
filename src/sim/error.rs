//! The error of a value out of its allowed range, shared by the plain-data sections.

/// A field outside its allowed range (or fields that do not go together): the message names
/// the field, its value and the allowed range. `config::ConfigError` wraps it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct FieldError(pub String);

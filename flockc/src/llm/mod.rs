//! The language-model front door: an OpenAI-compatible client, the generated system prompt, and
//! the dialogue with extraction and repair.

pub mod client;
pub mod config;
pub mod error;
pub mod eval;
pub mod prompt;
pub mod session;

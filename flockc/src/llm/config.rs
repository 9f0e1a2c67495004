//! Where the model is: flags, then the environment, then `~/.config/flock/config.toml`.

use std::path::PathBuf;

use serde::Deserialize;

use super::error::LlmError;

/// OpenAI's endpoint, used when only an API key is configured.
pub const OPENAI_URL: &str = "https://api.openai.com/v1";
/// The model used when none is configured.
pub const DEFAULT_MODEL: &str = "gpt-4o-mini";

/// The file `~/.config/flock/config.toml` (other keys and tables are left to other tools).
#[derive(Debug, Default, Deserialize)]
pub struct FileConfig {
    /// The server's `/v1` URL.
    pub base_url: Option<String>,
    /// The model name.
    pub model: Option<String>,
    /// The API key (the environment's `OPENAI_API_KEY` wins).
    pub api_key: Option<String>,
    /// The request timeout in seconds.
    pub timeout_s: Option<f64>,
    /// Stream replies as they arrive.
    pub stream: Option<bool>,
    /// The folder a model's programs may take fonts from by file name (`$FLOCK_FONTS` wins).
    pub fonts_dir: Option<String>,
}

/// A resolved model configuration.
#[derive(Debug, Clone)]
pub struct LlmConfig {
    /// The base URL, ending before `/chat/completions`.
    pub base_url: String,
    /// The model name.
    pub model: String,
    /// The bearer token, if any.
    pub api_key: Option<String>,
    /// The request timeout.
    pub timeout: std::time::Duration,
    /// Stream replies (SSE).
    pub stream: bool,
    /// Tries per request on 429 and 5xx.
    pub tries: u32,
    /// The first backoff; it doubles with each retry.
    pub backoff: std::time::Duration,
}

/// Flags that override the environment and the file.
#[derive(Debug, Default, Clone, clap::Args)]
pub struct LlmFlags {
    /// The OpenAI-compatible server's base URL (`http://localhost:11434/v1` for Ollama).
    #[arg(long, value_name = "URL")]
    pub llm_url: Option<String>,
    /// The model name.
    #[arg(long, value_name = "M")]
    pub model: Option<String>,
    /// The request timeout in seconds.
    #[arg(long, value_name = "SECONDS")]
    pub timeout: Option<f64>,
    /// Wait for whole replies instead of streaming them.
    #[arg(long)]
    pub no_stream: bool,
}

/// The config file's path: `$FLOCK_CONFIG`, `$XDG_CONFIG_HOME/flock/config.toml` or
/// `~/.config/flock/config.toml`.
pub fn config_path() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("FLOCK_CONFIG") {
        return Some(PathBuf::from(p));
    }
    config_dir().map(|d| d.join("config.toml"))
}

/// `$XDG_CONFIG_HOME/flock` or `~/.config/flock`.
pub fn config_dir() -> Option<PathBuf> {
    if let Some(x) = std::env::var_os("XDG_CONFIG_HOME").filter(|x| !x.is_empty()) {
        return Some(PathBuf::from(x).join("flock"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config").join("flock"))
}

/// `$XDG_STATE_HOME/flock` or `~/.local/state/flock`: where the REPL keeps its history.
pub fn state_dir() -> Option<PathBuf> {
    if let Some(x) = std::env::var_os("XDG_STATE_HOME").filter(|x| !x.is_empty()) {
        return Some(PathBuf::from(x).join("flock"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local").join("state").join("flock"))
}

fn env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}

/// Reads the config file, if there is one.
pub fn read_file() -> Result<FileConfig, LlmError> {
    let Some(path) = config_path() else {
        return Ok(FileConfig::default());
    };
    if !path.exists() {
        return Ok(FileConfig::default());
    }
    let fail = |detail: String| LlmError::Config {
        path: path.display().to_string(),
        detail,
    };
    let text = crate::input::read_text(&path, crate::input::MAX_DATA_BYTES)
        .map_err(|e| fail(format!("{e:#}")))?;
    toml::from_str(&text).map_err(|e| fail(e.to_string()))
}

/// Which fonts a program a model wrote may read: by file name only, from the fonts folder
/// (`$FLOCK_FONTS`, else `fonts_dir` in the config file) or the installed fonts. An unreadable
/// config file leaves the folder out; resolving the model reports it.
pub fn model_font_access() -> flock_stdlib::text::FontAccess {
    let folder = env("FLOCK_FONTS")
        .or_else(|| read_file().ok().and_then(|f| f.fonts_dir))
        .map(PathBuf::from);
    flock_stdlib::text::FontAccess::Confined { folder }
}

/// Resolves the configuration; `Err(LlmError::NotConfigured)` when there is neither a URL nor an
/// API key anywhere.
pub fn resolve(flags: &LlmFlags) -> Result<LlmConfig, LlmError> {
    let file = read_file()?;
    let api_key = env("OPENAI_API_KEY").or(file.api_key);
    let base_url = flags
        .llm_url
        .clone()
        .or_else(|| env("OPENAI_BASE_URL"))
        .or(file.base_url);
    let base_url = match (base_url, &api_key) {
        (Some(u), _) => u,
        (None, Some(_)) => OPENAI_URL.to_string(),
        (None, None) => return Err(LlmError::NotConfigured),
    };
    let model = flags
        .model
        .clone()
        .or_else(|| env("FLOCK_MODEL"))
        .or(file.model)
        .unwrap_or_else(|| DEFAULT_MODEL.to_string());
    let timeout_s = flags.timeout.or(file.timeout_s).unwrap_or(120.0);
    if !(timeout_s.is_finite() && timeout_s > 0.0) {
        return Err(LlmError::Config {
            path: "--timeout".into(),
            detail: format!("the timeout must be a positive number of seconds, not {timeout_s}"),
        });
    }
    Ok(LlmConfig {
        base_url: base_url.trim_end_matches('/').to_string(),
        model,
        api_key,
        timeout: std::time::Duration::from_secs_f64(timeout_s),
        stream: !flags.no_stream && file.stream.unwrap_or(true),
        tries: 3,
        backoff: std::time::Duration::from_millis(
            env("FLOCK_LLM_BACKOFF_MS")
                .and_then(|v| v.parse().ok())
                .unwrap_or(500),
        ),
    })
}

//! Why talking to a model failed, and how to configure one: used by both the configuration
//! and the client, so that neither imports the other for it.

/// How to configure a model, shown whenever none is configured or it cannot be reached.
pub const HOW_TO_CONFIGURE: &str = "\
configure an OpenAI-compatible model in one of these ways:
  OpenAI:     export OPENAI_API_KEY=sk-...   (optionally FLOCK_MODEL=gpt-4o)
  Ollama:     ollama serve; ollama pull qwen2.5-coder
              flockc repl --llm-url http://localhost:11434/v1 --model qwen2.5-coder
  llama.cpp:  llama-server -m model.gguf --port 8080
              flockc repl --llm-url http://localhost:8080/v1
  vLLM:       flockc repl --llm-url http://localhost:8000/v1 --model NAME
or write ~/.config/flock/config.toml:
  base_url = \"http://localhost:11434/v1\"
  model = \"qwen2.5-coder\"
  # api_key = \"sk-...\"   (or the OPENAI_API_KEY environment variable)";

/// Why a request failed. The messages follow flockc's `message\nhint: ...` convention.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    /// Neither a URL nor an API key is configured.
    #[error("no language model is configured\nhint: {HOW_TO_CONFIGURE}")]
    NotConfigured,
    /// The config file is wrong.
    #[error("{path}: {detail}")]
    Config {
        /// The file (or flag).
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// 401 or 403.
    #[error(
        "{url} refused the API key (HTTP {status})\nhint: check OPENAI_API_KEY (or `api_key` in ~/.config/flock/config.toml); local servers such as Ollama need no key"
    )]
    Unauthorized {
        /// The endpoint.
        url: String,
        /// The HTTP status.
        status: u16,
    },
    /// 404: usually an unknown model, or a base URL without `/v1`.
    #[error(
        "{url} answered 404: the model `{model}` is unknown there, or the URL is wrong ({detail})\nhint: pass a model the server has with `--model` (`ollama list` shows Ollama's), and a base URL ending in `/v1`"
    )]
    NotFound {
        /// The endpoint.
        url: String,
        /// The model asked for.
        model: String,
        /// The server's message.
        detail: String,
    },
    /// Nothing listens at the URL.
    #[error("cannot connect to {url}: {detail}\nhint: is the server running? {HOW_TO_CONFIGURE}")]
    Connect {
        /// The endpoint.
        url: String,
        /// The underlying error.
        detail: String,
    },
    /// No answer in time.
    #[error(
        "{url} did not answer within {secs:.0} s\nhint: raise the limit with `--timeout SECONDS` (or `timeout_s` in the config file)"
    )]
    Timeout {
        /// The endpoint.
        url: String,
        /// The timeout.
        secs: f64,
    },
    /// 429 on every try.
    #[error(
        "{url} is rate-limiting requests (HTTP 429) after {tries} tries\nhint: wait a little and try again, or check the account's quota"
    )]
    RateLimited {
        /// The endpoint.
        url: String,
        /// How many tries were made.
        tries: u32,
    },
    /// 5xx on every try.
    #[error("{url} failed with HTTP {status} after {tries} tries: {detail}")]
    Server {
        /// The endpoint.
        url: String,
        /// The last status.
        status: u16,
        /// How many tries were made.
        tries: u32,
        /// The server's message.
        detail: String,
    },
    /// Another 4xx.
    #[error("{url} rejected the request with HTTP {status}: {detail}")]
    Rejected {
        /// The endpoint.
        url: String,
        /// The status.
        status: u16,
        /// The server's message.
        detail: String,
    },
    /// The reply is not the JSON an OpenAI-compatible server sends.
    #[error("{url} sent a reply that is not an OpenAI chat completion: {detail}")]
    Malformed {
        /// The endpoint.
        url: String,
        /// What was wrong.
        detail: String,
    },
    /// The reply has no text.
    #[error("the model `{model}` returned an empty reply\nhint: try again, or try another model")]
    Empty {
        /// The model.
        model: String,
    },
    /// The reply is larger than any program could be.
    #[error(
        "{url} sent more than {limit_mib} MiB in one reply; the reply was cut off\nhint: a Flock program is a few kilobytes; check that the server is an OpenAI-compatible chat endpoint"
    )]
    TooLarge {
        /// The endpoint.
        url: String,
        /// The limit, in MiB.
        limit_mib: u64,
    },
    /// The user pressed Ctrl-C.
    #[error("the request was cancelled")]
    Cancelled,
    /// Another transport error.
    #[error("the request to {url} failed: {detail}")]
    Transport {
        /// The endpoint.
        url: String,
        /// The underlying error.
        detail: String,
    },
}

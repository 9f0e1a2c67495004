//! A small OpenAI-compatible chat client (`POST {base}/chat/completions`): blocking requests,
//! streaming by reading the server-sent events line by line, retries with backoff.

use std::io::{BufRead as _, BufReader, Read};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::config::LlmConfig;
use super::error::LlmError;

/// One message of the dialogue.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    /// `system`, `user` or `assistant`.
    pub role: String,
    /// The text.
    pub content: String,
}

impl Message {
    /// A message with the given role.
    pub fn new(role: &str, content: impl Into<String>) -> Self {
        Message {
            role: role.to_string(),
            content: content.into(),
        }
    }
}

/// The most bytes one HTTP reply may have (a streamed reply's events together): a program is
/// a few kilobytes, and the compiler refuses sources over 1 MiB anyway.
pub const MAX_REPLY_BYTES: u64 = 4 << 20;

/// A reader over an HTTP body that fails once `deadline` has passed or more than `limit` bytes
/// were read, so that neither a slow endless stream nor a fast one can hold `flockc`.
struct Bounded<R> {
    inner: R,
    deadline: Instant,
    remaining: u64,
}

impl<R> Bounded<R> {
    fn new(inner: R, deadline: Instant) -> Self {
        Bounded {
            inner,
            deadline,
            remaining: MAX_REPLY_BYTES,
        }
    }
}

impl<R: Read> Read for Bounded<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if Instant::now() >= self.deadline {
            return Err(std::io::ErrorKind::TimedOut.into());
        }
        if self.remaining == 0 {
            return Err(std::io::ErrorKind::FileTooLarge.into());
        }
        let at_most = buf
            .len()
            .min(usize::try_from(self.remaining).unwrap_or(usize::MAX));
        let n = self.inner.read(&mut buf[..at_most])?;
        self.remaining -= n as u64;
        Ok(n)
    }
}

/// Something that answers a dialogue: the HTTP client, or a script in tests.
pub trait Chat {
    /// Sends the messages and returns the reply's text; `on_delta` sees the text as it arrives.
    fn chat(
        &self,
        messages: &[Message],
        on_delta: &mut dyn FnMut(&str),
    ) -> Result<String, LlmError>;
    /// A name for messages: the model.
    fn name(&self) -> String;
}

/// The HTTP client for one configured server and model.
pub struct ChatClient {
    http: reqwest::blocking::Client,
    /// The configuration.
    pub config: LlmConfig,
    /// Set (by a Ctrl-C handler) to abandon the request in progress.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

#[derive(Serialize)]
struct Request<'a> {
    model: &'a str,
    messages: &'a [Message],
    stream: bool,
    temperature: f64,
}

fn truncate(s: &str, n: usize) -> String {
    let s = s.trim();
    match s.char_indices().nth(n) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// The message an error body carries: `{"error": {"message": ...}}`, else the text.
fn error_detail(body: &str) -> String {
    serde_json::from_str::<serde_json::Value>(body)
        .ok()
        .and_then(|v| {
            v.pointer("/error/message")
                .or_else(|| v.get("error"))
                .and_then(|m| m.as_str().map(str::to_string))
        })
        .unwrap_or_else(|| truncate(body, 200))
}

/// The content of a non-streamed chat completion.
pub fn parse_completion(body: &str) -> Result<String, String> {
    let v: serde_json::Value =
        serde_json::from_str(body).map_err(|e| format!("{e} in `{}`", truncate(body, 80)))?;
    let choice = v
        .pointer("/choices/0")
        .ok_or_else(|| format!("no `choices` in `{}`", truncate(body, 80)))?;
    Ok(choice
        .pointer("/message/content")
        .and_then(|c| c.as_str())
        .unwrap_or("")
        .to_string())
}

impl ChatClient {
    /// A client for the configuration.
    pub fn new(config: LlmConfig) -> Result<Self, LlmError> {
        let http = reqwest::blocking::Client::builder()
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .timeout(config.timeout)
            .build()
            .map_err(|e| LlmError::Transport {
                url: config.base_url.clone(),
                detail: e.to_string(),
            })?;
        Ok(ChatClient {
            http,
            config,
            cancel: None,
        })
    }

    fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::SeqCst))
    }

    fn url(&self) -> String {
        format!("{}/chat/completions", self.config.base_url)
    }

    fn transport_error(&self, e: &reqwest::Error) -> LlmError {
        let url = self.url();
        let mut detail = e.to_string();
        let mut source = std::error::Error::source(e);
        while let Some(s) = source {
            detail = s.to_string();
            source = s.source();
        }
        if e.is_timeout() {
            LlmError::Timeout {
                url,
                secs: self.config.timeout.as_secs_f64(),
            }
        } else if e.is_connect() {
            LlmError::Connect { url, detail }
        } else {
            LlmError::Transport { url, detail }
        }
    }

    /// Reads a streamed (SSE) reply; a server that answers with plain JSON is accepted too.
    fn read_stream(
        &self,
        response: reqwest::blocking::Response,
        deadline: Instant,
        on_delta: &mut dyn FnMut(&str),
    ) -> Result<String, LlmError> {
        let url = self.url();
        let is_sse = response
            .headers()
            .get(reqwest::header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.contains("event-stream"));
        let mut reader = BufReader::new(Bounded::new(response, deadline));
        if !is_sse {
            let body = self.read_body(reader, deadline)?;
            let text = parse_completion(&body).map_err(|detail| LlmError::Malformed {
                url: url.clone(),
                detail,
            })?;
            on_delta(&text);
            return Ok(text);
        }
        let mut text = String::new();
        let mut line = String::new();
        loop {
            line.clear();
            let n = reader.read_line(&mut line).map_err(|e| self.io_error(&e))?;
            if self.cancelled() {
                return Err(LlmError::Cancelled);
            }
            if n == 0 {
                break;
            }
            let Some(data) = line.trim_end().strip_prefix("data:") else {
                continue;
            };
            let data = data.trim();
            if data == "[DONE]" {
                break;
            }
            if data.is_empty() {
                continue;
            }
            let v: serde_json::Value =
                serde_json::from_str(data).map_err(|e| LlmError::Malformed {
                    url: url.clone(),
                    detail: format!("{e} in the event `{}`", truncate(data, 80)),
                })?;
            if let Some(msg) = v.pointer("/error/message").and_then(|m| m.as_str()) {
                return Err(LlmError::Rejected {
                    url,
                    status: 200,
                    detail: msg.to_string(),
                });
            }
            if let Some(delta) = v
                .pointer("/choices/0/delta/content")
                .and_then(|c| c.as_str())
            {
                text.push_str(delta);
                on_delta(delta);
            }
        }
        Ok(text)
    }

    /// Reads a whole (non-streamed) body within the deadline and the size limit.
    fn read_body(&self, reader: impl Read, deadline: Instant) -> Result<String, LlmError> {
        let mut bytes = Vec::new();
        Bounded::new(reader, deadline)
            .read_to_end(&mut bytes)
            .map_err(|e| self.io_error(&e))?;
        String::from_utf8(bytes).map_err(|e| LlmError::Malformed {
            url: self.url(),
            detail: format!(
                "the reply is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        })
    }

    fn io_error(&self, e: &std::io::Error) -> LlmError {
        if e.kind() == std::io::ErrorKind::FileTooLarge {
            return LlmError::TooLarge {
                url: self.url(),
                limit_mib: MAX_REPLY_BYTES >> 20,
            };
        }
        let timed_out = e.kind() == std::io::ErrorKind::TimedOut
            || e.to_string().to_lowercase().contains("timed out");
        if timed_out {
            LlmError::Timeout {
                url: self.url(),
                secs: self.config.timeout.as_secs_f64(),
            }
        } else {
            LlmError::Transport {
                url: self.url(),
                detail: e.to_string(),
            }
        }
    }
}

/// The wait a `Retry-After: SECONDS` header asks for, if it is small enough to honour.
fn retry_after(response: &reqwest::blocking::Response) -> Option<Duration> {
    let secs: f64 = response
        .headers()
        .get(reqwest::header::RETRY_AFTER)?
        .to_str()
        .ok()?
        .trim()
        .parse()
        .ok()?;
    (secs.is_finite() && (0.0..=20.0).contains(&secs)).then(|| Duration::from_secs_f64(secs))
}

impl Chat for ChatClient {
    fn name(&self) -> String {
        format!("{} at {}", self.config.model, self.config.base_url)
    }

    fn chat(
        &self,
        messages: &[Message],
        on_delta: &mut dyn FnMut(&str),
    ) -> Result<String, LlmError> {
        let url = self.url();
        let body = Request {
            model: &self.config.model,
            messages,
            stream: self.config.stream,
            temperature: 0.2,
        };
        let tries = self.config.tries.max(1);
        let mut backoff = self.config.backoff;
        let mut last_err = None;
        for attempt in 1..=tries {
            // `--timeout` bounds the whole reply, streamed or not, from the request on.
            let deadline = Instant::now() + self.config.timeout;
            let mut req = self.http.post(&url).json(&body);
            if let Some(key) = &self.config.api_key {
                req = req.bearer_auth(key);
            }
            let response = match req.send() {
                Ok(r) => r,
                Err(_) if self.cancelled() => return Err(LlmError::Cancelled),
                Err(e) => return Err(self.transport_error(&e)),
            };
            if self.cancelled() {
                return Err(LlmError::Cancelled);
            }
            let status = response.status().as_u16();
            if (200..300).contains(&status) {
                let text = if self.config.stream {
                    self.read_stream(response, deadline, on_delta)?
                } else {
                    let body = self.read_body(response, deadline)?;
                    let text = parse_completion(&body).map_err(|detail| LlmError::Malformed {
                        url: url.clone(),
                        detail,
                    })?;
                    on_delta(&text);
                    text
                };
                if text.trim().is_empty() {
                    return Err(LlmError::Empty {
                        model: self.config.model.clone(),
                    });
                }
                return Ok(text);
            }
            let wait = retry_after(&response);
            let detail = error_detail(&self.read_body(response, deadline).unwrap_or_default());
            let err = match status {
                401 | 403 => return Err(LlmError::Unauthorized { url, status }),
                404 => {
                    return Err(LlmError::NotFound {
                        url,
                        model: self.config.model.clone(),
                        detail,
                    });
                }
                429 => LlmError::RateLimited {
                    url: url.clone(),
                    tries: attempt,
                },
                500..=599 => LlmError::Server {
                    url: url.clone(),
                    status,
                    tries: attempt,
                    detail,
                },
                _ => {
                    return Err(LlmError::Rejected {
                        url,
                        status,
                        detail,
                    });
                }
            };
            last_err = Some(err);
            if attempt < tries {
                std::thread::sleep(wait.unwrap_or(backoff));
                if self.cancelled() {
                    return Err(LlmError::Cancelled);
                }
                backoff *= 2;
            }
        }
        Err(last_err.unwrap_or(LlmError::NotConfigured))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completion_content_is_extracted() {
        let body = r#"{"choices":[{"message":{"role":"assistant","content":"hi"}}]}"#;
        assert_eq!(parse_completion(body).unwrap(), "hi");
        assert!(parse_completion("{nope").is_err());
        assert!(parse_completion("{}").is_err());
    }

    #[test]
    fn error_bodies_are_summarised() {
        assert_eq!(error_detail(r#"{"error":{"message":"bad"}}"#), "bad");
        assert_eq!(error_detail("plain"), "plain");
    }
}

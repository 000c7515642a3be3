//! AWS credentials and settings from the standard places only: the `AWS_*` environment
//! variables (read by object_store itself), else the shared files — `~/.aws/credentials`
//! (`AWS_SHARED_CREDENTIALS_FILE`) for keys and `~/.aws/config` (`AWS_CONFIG_FILE`) for the
//! region and endpoint — under the profile `AWS_PROFILE` (default `default`). Nothing here
//! is ever logged or put in an error message.

use std::collections::BTreeMap;
use std::path::PathBuf;

/// What the shared files give for one profile.
#[derive(Default)]
pub struct FromFiles {
    /// `aws_access_key_id`, `aws_secret_access_key`, `aws_session_token`.
    pub keys: Option<(String, String, Option<String>)>,
    /// `region`.
    pub region: Option<String>,
    /// `endpoint_url`.
    pub endpoint: Option<String>,
}

fn env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.is_empty())
}

fn home_file(var: &str, rel: &str) -> Option<PathBuf> {
    env(var).map(PathBuf::from).or_else(|| env("HOME").map(|h| PathBuf::from(h).join(rel)))
}

/// The `[section]`s of an INI file, each a map of lower-case keys.
fn sections(text: &str) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut current = String::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = name.trim().to_string();
            continue;
        }
        if let Some((k, v)) = line.split_once('=') {
            out.entry(current.clone()).or_default().insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
        }
    }
    out
}

/// Whether the environment already names credentials object_store reads by itself.
pub fn in_environment() -> bool {
    (env("AWS_ACCESS_KEY_ID").is_some() && env("AWS_SECRET_ACCESS_KEY").is_some())
        || env("AWS_WEB_IDENTITY_TOKEN_FILE").is_some()
        || env("AWS_CONTAINER_CREDENTIALS_RELATIVE_URI").is_some()
        || env("AWS_CONTAINER_CREDENTIALS_FULL_URI").is_some()
}

/// The profile's keys, region and endpoint from the shared files (missing files give
/// nothing).
pub fn from_files() -> FromFiles {
    let profile = env("AWS_PROFILE").unwrap_or_else(|| "default".into());
    let mut found = FromFiles::default();
    let read = |p: Option<PathBuf>| p.and_then(|p| std::fs::read_to_string(p).ok()).map(|t| sections(&t));
    if let Some(creds) = read(home_file("AWS_SHARED_CREDENTIALS_FILE", ".aws/credentials")) {
        if let Some(s) = creds.get(&profile) {
            if let (Some(id), Some(secret)) = (s.get("aws_access_key_id"), s.get("aws_secret_access_key")) {
                found.keys = Some((id.clone(), secret.clone(), s.get("aws_session_token").cloned()));
            }
        }
    }
    if let Some(config) = read(home_file("AWS_CONFIG_FILE", ".aws/config")) {
        let name = if profile == "default" { "default".to_string() } else { format!("profile {profile}") };
        if let Some(s) = config.get(&name) {
            found.region = s.get("region").cloned();
            found.endpoint = s.get("endpoint_url").cloned();
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_read_profiles_with_comments_and_spaces() {
        let text = "# comment\n[default]\naws_access_key_id = AK\nAWS_Secret_Access_Key=SK\n\n[profile ci]\nregion = eu-west-1\n";
        let s = sections(text);
        assert_eq!(s["default"]["aws_access_key_id"], "AK");
        assert_eq!(s["default"]["aws_secret_access_key"], "SK");
        assert_eq!(s["profile ci"]["region"], "eu-west-1");
    }
}

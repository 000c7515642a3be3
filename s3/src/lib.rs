//! The node cache's remote tier on S3, or any S3-compatible store (MinIO, Ceph, moto),
//! through the `object_store` crate: [`S3Tier`] implements `descry_graph`'s
//! [`RemoteTier`].
//!
//! `--cache-remote s3://bucket/prefix` puts entries at
//! `prefix/entries/<k[0..2]>/<key>/…` (the local layout) and a marker,
//! `prefix/descry-cache.json`, holding the entry format and codec versions of the descry
//! that first used the prefix: a descry whose entries would not read is refused when it
//! opens the remote, before anything runs. Opening also checks the endpoint, the
//! credentials and the bucket, each failure with its own message.
//!
//! Settings come from the standard AWS environment variables (`AWS_ACCESS_KEY_ID`,
//! `AWS_SECRET_ACCESS_KEY`, `AWS_SESSION_TOKEN`, `AWS_REGION`/`AWS_DEFAULT_REGION`,
//! `AWS_ENDPOINT_URL`), else the shared files (`~/.aws/credentials`, `~/.aws/config`,
//! `AWS_PROFILE`); credentials are never logged. An `http://` endpoint (a local test
//! server) is allowed as given.

mod credentials;
mod errors;

use std::io::{Read, Write};
use std::path::Path;
use std::time::Duration;

use descry_graph::cache::{key::FORMAT, Codecs, RemoteTier};
use futures::StreamExt;
use object_store::aws::{AmazonS3, AmazonS3Builder, AmazonS3ConfigKey};
use object_store::path::Path as ObjectPath;
use object_store::{ClientConfigKey, ObjectStore, PutMode, PutOptions, PutPayload, RetryConfig, WriteMultipart};

use errors::describe;

/// Files larger than this go up in parts (multipart upload).
const MULTIPART_FROM: u64 = 16 << 20;

/// The size of each part of a multipart upload.
const PART: usize = 8 << 20;

/// The marker object under the prefix.
const MARKER: &str = "descry-cache.json";

/// An S3 bucket and prefix as the cache's remote tier.
pub struct S3Tier {
    store: AmazonS3,
    bucket: String,
    prefix: String,
    /// The endpoint given (`AWS_ENDPOINT_URL` or the profile's), `None` for AWS itself.
    endpoint: Option<String>,
    rt: tokio::runtime::Runtime,
}

/// `s3://bucket/prefix` split into bucket and prefix (without slashes at its ends).
fn parse_url(url: &str) -> Result<(String, String), String> {
    let rest = url.strip_prefix("s3://").ok_or_else(|| {
        format!("--cache-remote `{url}` is not an S3 URL: give s3://BUCKET/PREFIX (the endpoint comes from AWS_ENDPOINT_URL)")
    })?;
    let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
    if bucket.is_empty() {
        return Err(format!("--cache-remote `{url}` names no bucket: give s3://BUCKET/PREFIX"));
    }
    Ok((bucket.to_string(), prefix.trim_matches('/').to_string()))
}

/// The client for `bucket`, with settings from the environment and the shared files.
fn build(bucket: &str) -> Result<(AmazonS3, Option<String>), String> {
    let files = credentials::from_files();
    let mut builder = AmazonS3Builder::from_env().with_bucket_name(bucket);
    if !credentials::in_environment() {
        let Some((id, secret, token)) = files.keys else {
            return Err("no AWS credentials: set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY, or give a profile in \
                        ~/.aws/credentials (AWS_PROFILE picks one)"
                .into());
        };
        builder = builder.with_access_key_id(id).with_secret_access_key(secret);
        if let Some(t) = token {
            builder = builder.with_token(t);
        }
    }
    let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    if env("AWS_REGION").is_none() && env("AWS_DEFAULT_REGION").is_none() {
        builder = builder.with_region(files.region.unwrap_or_else(|| "us-east-1".into()));
    }
    let endpoint = env("AWS_ENDPOINT_URL").or_else(|| env("AWS_ENDPOINT")).or(files.endpoint);
    // Client settings go in one by one: `with_client_options` would drop those of the
    // environment (AWS_ALLOW_HTTP and the like).
    builder = builder
        .with_config(AmazonS3ConfigKey::Client(ClientConfigKey::ConnectTimeout), "5s")
        .with_config(AmazonS3ConfigKey::Client(ClientConfigKey::Timeout), "600s");
    if let Some(e) = &endpoint {
        builder = builder.with_endpoint(e);
        if e.starts_with("http://") {
            builder = builder.with_allow_http(true);
        }
    }
    let retry = RetryConfig { max_retries: 3, retry_timeout: Duration::from_secs(30), ..Default::default() };
    let store = builder.with_retry(retry).build().map_err(|e| e.to_string())?;
    Ok((store, endpoint))
}

/// The marker's text for this build: entry format and codec versions.
fn marker_text(codecs: &Codecs) -> String {
    let versions: serde_json::Map<String, serde_json::Value> =
        codecs.iter().map(|(name, c)| (name.to_string(), c.version().into())).collect();
    let marker = serde_json::json!({"descry": env!("CARGO_PKG_VERSION"), "format": FORMAT, "codecs": versions});
    serde_json::to_string_pretty(&marker).unwrap_or_default()
}

/// Why a marker written by another descry rules this one out, if it does.
fn incompatible(marker: &serde_json::Value, codecs: &Codecs) -> Option<String> {
    let by = marker["descry"].as_str().unwrap_or("an unknown version");
    let format = marker["format"].as_u64();
    if format != Some(FORMAT as u64) {
        let f = format.map_or("an unknown format".to_string(), |f| format!("format {f}"));
        return Some(format!("its entries were written by descry {by} in {f}; this descry reads format {FORMAT}"));
    }
    let theirs = marker["codecs"].as_object()?;
    let differ: Vec<String> = codecs
        .iter()
        .filter_map(|(name, c)| {
            let v = theirs.get(*name)?.as_u64()?;
            (v != c.version() as u64).then(|| format!("{name} v{v} there, v{} here", c.version()))
        })
        .collect();
    (!differ.is_empty()).then(|| format!("descry {by} wrote its values with other codecs ({})", differ.join(", ")))
}

impl S3Tier {
    /// Opens `url` (`s3://bucket/prefix`): checks that the endpoint answers, the
    /// credentials are accepted, the bucket exists, and that the prefix holds entries this
    /// descry reads (writing the marker on first use).
    pub fn open(url: &str, codecs: &Codecs) -> Result<S3Tier, String> {
        let (bucket, prefix) = parse_url(url)?;
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("descry-s3")
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the S3 client's runtime: {e}"))?;
        let (store, endpoint) = build(&bucket).map_err(|e| format!("--cache-remote {url}: {e}"))?;
        let tier = S3Tier { store, bucket, prefix, endpoint, rt };
        tier.check_marker(codecs).map_err(|e| format!("--cache-remote {url}: {e}"))?;
        Ok(tier)
    }

    fn path(&self, rel: &str) -> ObjectPath {
        ObjectPath::from(if self.prefix.is_empty() { rel.to_string() } else { format!("{}/{rel}", self.prefix) })
    }

    fn entry_prefix(&self, key: &str) -> String {
        format!("entries/{}/{key}", key.get(..2).unwrap_or(key))
    }

    fn object(&self, key: &str, name: &str) -> ObjectPath {
        self.path(&format!("{}/{name}", self.entry_prefix(key)))
    }

    fn describe(&self, e: object_store::Error) -> String {
        describe(e, self.endpoint.as_deref().unwrap_or("AWS S3"), &self.bucket)
    }

    /// Reads the marker (writing it on first use) and refuses an incompatible one.
    fn check_marker(&self, codecs: &Codecs) -> Result<(), String> {
        let path = self.path(MARKER);
        let text = self.rt.block_on(async {
            match self.store.get(&path).await {
                Ok(r) => r.bytes().await.map(Some),
                Err(object_store::Error::NotFound { source, .. }) if !errors::no_bucket(source.as_ref()) => Ok(None),
                Err(e) => Err(e),
            }
        });
        match text.map_err(|e| self.describe(e))? {
            Some(bytes) => {
                let marker: serde_json::Value = serde_json::from_slice(&bytes)
                    .map_err(|e| format!("its {MARKER} is not descry's ({e}): give a prefix of its own"))?;
                match incompatible(&marker, codecs) {
                    Some(why) => Err(format!(
                        "{why}: point --cache-remote at another prefix (one per descry version), or empty this one"
                    )),
                    None => Ok(()),
                }
            }
            None => {
                let payload = PutPayload::from(marker_text(codecs).into_bytes());
                let opts = PutOptions { mode: PutMode::Create, ..Default::default() };
                match self.rt.block_on(self.store.put_opts(&path, payload, opts)) {
                    Ok(_) | Err(object_store::Error::AlreadyExists { .. }) => Ok(()),
                    Err(e) => Err(self.describe(e)),
                }
            }
        }
    }

    /// Uploads `from` in parts, unless the object is there already.
    async fn put_large(&self, path: &ObjectPath, from: &Path) -> Result<bool, String> {
        match self.store.head(path).await {
            Ok(_) => return Ok(false),
            Err(object_store::Error::NotFound { .. }) => {}
            Err(e) => return Err(self.describe(e)),
        }
        let upload = self.store.put_multipart(path).await.map_err(|e| self.describe(e))?;
        let mut writer = WriteMultipart::new_with_chunk_size(upload, PART);
        let mut file = std::fs::File::open(from).map_err(|e| format!("cannot read `{}`: {e}", from.display()))?;
        let mut buf = vec![0u8; PART];
        loop {
            let n = file.read(&mut buf).map_err(|e| format!("cannot read `{}`: {e}", from.display()))?;
            if n == 0 {
                break;
            }
            writer.wait_for_capacity(4).await.map_err(|e| self.describe(e))?;
            writer.write(&buf[..n]);
        }
        writer.finish().await.map_err(|e| self.describe(e))?;
        Ok(true)
    }
}

impl RemoteTier for S3Tier {
    fn location(&self) -> String {
        let at = self.endpoint.as_ref().map(|e| format!(" at {e}")).unwrap_or_default();
        format!("s3://{}/{}{at}", self.bucket, self.prefix)
    }

    fn get(&self, key: &str, name: &str, to: &Path) -> Result<bool, String> {
        let path = self.object(key, name);
        self.rt.block_on(async {
            let result = match self.store.get(&path).await {
                Ok(r) => r,
                Err(object_store::Error::NotFound { .. }) => return Ok(false),
                Err(e) => return Err(self.describe(e)),
            };
            let mut file = std::fs::File::create(to).map_err(|e| format!("cannot write `{}`: {e}", to.display()))?;
            let mut stream = result.into_stream();
            while let Some(chunk) = stream.next().await {
                let chunk = chunk.map_err(|e| self.describe(e))?;
                file.write_all(&chunk).map_err(|e| format!("cannot write `{}`: {e}", to.display()))?;
            }
            Ok(true)
        })
    }

    fn put_new(&self, key: &str, name: &str, from: &Path) -> Result<bool, String> {
        let path = self.object(key, name);
        let size = std::fs::metadata(from).map_err(|e| format!("cannot read `{}`: {e}", from.display()))?.len();
        if size >= MULTIPART_FROM {
            return self.rt.block_on(self.put_large(&path, from));
        }
        let bytes = std::fs::read(from).map_err(|e| format!("cannot read `{}`: {e}", from.display()))?;
        let opts = PutOptions { mode: PutMode::Create, ..Default::default() };
        match self.rt.block_on(self.store.put_opts(&path, PutPayload::from(bytes), opts)) {
            Ok(_) => Ok(true),
            Err(object_store::Error::AlreadyExists { .. }) => Ok(false),
            Err(e) => Err(self.describe(e)),
        }
    }

    fn remove(&self, key: &str) -> Result<(), String> {
        let prefix = self.path(&self.entry_prefix(key));
        self.rt.block_on(async {
            let objects: Vec<_> = self.store.list(Some(&prefix)).collect().await;
            for o in objects {
                let o = o.map_err(|e| self.describe(e))?;
                match self.store.delete(&o.location).await {
                    Ok(()) | Err(object_store::Error::NotFound { .. }) => {}
                    Err(e) => return Err(self.describe(e)),
                }
            }
            Ok(())
        })
    }

    fn keys(&self) -> Result<Vec<String>, String> {
        let prefix = self.path("entries");
        self.rt.block_on(async {
            let mut keys = Vec::new();
            let mut listing = self.store.list(Some(&prefix));
            while let Some(o) = listing.next().await {
                let o = o.map_err(|e| self.describe(e))?;
                let parts: Vec<_> = o.location.parts().map(|p| p.as_ref().to_string()).collect();
                if let [.., key, last] = parts.as_slice() {
                    if last == "entry.json" {
                        keys.push(key.clone());
                    }
                }
            }
            keys.sort();
            Ok(keys)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_give_bucket_and_prefix() {
        assert_eq!(parse_url("s3://b/p/q/").unwrap(), ("b".to_string(), "p/q".to_string()));
        assert_eq!(parse_url("s3://b").unwrap(), ("b".to_string(), String::new()));
        assert!(parse_url("http://b/p").unwrap_err().contains("not an S3 URL"));
        assert!(parse_url("s3:///p").unwrap_err().contains("names no bucket"));
    }

    #[test]
    fn a_marker_of_another_format_or_codec_is_incompatible() {
        let codecs = Codecs::new();
        let ok = serde_json::json!({"descry": "0.1.0", "format": FORMAT, "codecs": {}});
        assert_eq!(incompatible(&ok, &codecs), None);
        let old = serde_json::json!({"descry": "0.0.9", "format": FORMAT + 1, "codecs": {}});
        let why = incompatible(&old, &codecs).unwrap();
        assert!(why.contains("descry 0.0.9") && why.contains(&format!("format {}", FORMAT + 1)), "{why}");
    }
}

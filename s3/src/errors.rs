//! object_store's errors as messages that say what is wrong and what to do: the endpoint
//! does not answer, the credentials are refused, the bucket does not exist. Credentials
//! are never part of a message.

use std::error::Error as _;

/// The whole chain of an error's sources, as one line.
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let next = s.to_string();
        if !text.contains(&next) {
            text.push_str(": ");
            text.push_str(&next);
        }
        source = s.source();
    }
    text
}

/// Whether a not-found error is S3's `NoSuchBucket`.
pub fn no_bucket(source: &(dyn std::error::Error + Send + Sync + 'static)) -> bool {
    chain(source).contains("NoSuchBucket")
}

/// A message for `e`, met talking to `endpoint` about `bucket`.
pub fn describe(e: object_store::Error, endpoint: &str, bucket: &str) -> String {
    let text = chain(&e);
    match &e {
        object_store::Error::NotFound { source, .. } if no_bucket(source.as_ref()) => {
            format!("the bucket `{bucket}` does not exist at {endpoint}: create it, or name another in --cache-remote")
        }
        object_store::Error::PermissionDenied { .. } | object_store::Error::Unauthenticated { .. } => format!(
            "{endpoint} refused the credentials for bucket `{bucket}` ({}): check AWS_ACCESS_KEY_ID and \
             AWS_SECRET_ACCESS_KEY, or the profile in ~/.aws/credentials",
            s3_code(&text).unwrap_or("access denied")
        ),
        _ if e.source().is_some_and(|s| {
            let t = chain(s);
            t.contains("error sending request") || t.contains("onnect") || t.contains("dns error")
        }) =>
        {
            format!(
                "cannot reach the S3 endpoint {endpoint} ({}): check AWS_ENDPOINT_URL and the network",
                short(&text)
            )
        }
        _ => format!("S3 at {endpoint}: {}", short(&text)),
    }
}

/// The `<Code>` of an S3 XML error body.
fn s3_code(text: &str) -> Option<&str> {
    let start = text.find("<Code>")? + "<Code>".len();
    let len = text[start..].find("</Code>")?;
    Some(&text[start..start + len])
}

/// The first 300 characters of a message (S3's XML error bodies can be long).
fn short(text: &str) -> String {
    let t: String = text.chars().take(300).collect();
    if t.len() < text.len() {
        format!("{t}…")
    } else {
        t
    }
}

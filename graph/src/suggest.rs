//! "Did you mean …?" suggestions for misspelt names.

/// The candidate closest to `wrong`, if it is close enough to be a plausible typo.
pub fn closest<'a, I>(wrong: &str, candidates: I) -> Option<String>
where
    I: IntoIterator<Item = &'a str>,
{
    candidates
        .into_iter()
        .map(|c| (strsim::jaro_winkler(wrong, c), c))
        .filter(|(score, _)| *score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c.to_string())
}

/// A help line: "did you mean `x`?" or, failing that, the list of valid names.
pub fn help<'a, I>(wrong: &str, candidates: I, what: &str) -> Option<String>
where
    I: IntoIterator<Item = &'a str>,
{
    let all: Vec<&str> = candidates.into_iter().collect();
    if let Some(best) = closest(wrong, all.iter().copied()) {
        return Some(format!("did you mean `{best}`?"));
    }
    if all.is_empty() {
        None
    } else {
        let list: Vec<String> = all.iter().map(|c| format!("`{c}`")).collect();
        Some(format!("valid {what}: {}", list.join(", ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_close_names_only() {
        assert_eq!(closest("sorce.images", ["source.images", "io.write_images"]).as_deref(), Some("source.images"));
        assert_eq!(closest("zzz", ["source.images"]), None);
        assert_eq!(help("zzz", ["a", "b"], "ports").as_deref(), Some("valid ports: `a`, `b`"));
    }
}

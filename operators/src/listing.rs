//! Lists in messages: the first few items, and how many more there are.

use std::fmt::Display;

/// `items` joined by commas, at most `shown` of them, then " and N more" when there are more.
pub fn listed<T: Display>(items: &[T], shown: usize) -> String {
    let head: Vec<String> = items.iter().take(shown).map(T::to_string).collect();
    match items.len().saturating_sub(shown) {
        0 => head.join(", "),
        more => format!("{} and {more} more", head.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::listed;

    #[test]
    fn lists_a_few_and_counts_the_rest() {
        assert_eq!(listed(&[3, 7], 10), "3, 7");
        assert_eq!(listed(&[1, 2, 3, 4], 2), "1, 2 and 2 more");
        assert_eq!(listed::<u8>(&[], 3), "");
    }
}

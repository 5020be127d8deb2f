//! Finding a field in the text of a RON or JSON file, for the line and column of an error
//! about a value that serde read (serde keeps no positions).

/// The byte offset of the first key `key` at or after byte `from`: the name as a whole word
/// followed by `:` (RON `key:`, JSON `"key":`).
pub(crate) fn find_key(text: &str, from: usize, key: &str) -> Option<usize> {
    let mut search = from;
    while let Some(i) = text.get(search..)?.find(key) {
        let start = search + i;
        let end = start + key.len();
        let before_ok = text[..start]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        let after = &text[end..];
        let after = after.strip_prefix('"').unwrap_or(after);
        if before_ok && after.trim_start().starts_with(':') {
            return Some(start);
        }
        search = end;
    }
    None
}

/// The 1-based line and column (in characters) of byte `at` of `text`.
pub(crate) fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The 1-based line and column of the field `path`: each key of the path searched after the
/// previous one (`camera`, then `fov_deg`); `None` when the first key is not written (a
/// default), else the last key found.
pub(crate) fn locate_path(text: &str, path: &[&str]) -> Option<(usize, usize)> {
    let mut from = 0;
    let mut found = None;
    for key in path {
        match find_key(text, from, key) {
            Some(start) => {
                found = Some(start);
                from = start + key.len();
            }
            None => break,
        }
    }
    found.map(|at| line_column(text, at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_found_as_whole_words_in_ron_and_json() {
        let ron = "(\n  folded_chain: (base_arcsec: 1.0),\n  chain: (base_arcsec: 2.0),\n)";
        assert_eq!(locate_path(ron, &["chain", "base_arcsec"]), Some((3, 11)));
        assert_eq!(locate_path(ron, &["base_arcsec"]), Some((2, 18)));
        let json =
            "{\n  \"folded_chain\": {\"base_arcsec\": 1},\n  \"chain\": {\"base_arcsec\": 2}\n}";
        assert_eq!(locate_path(json, &["chain", "base_arcsec"]), Some((3, 14)));
        assert_eq!(locate_path(json, &["seed"]), None);
        // A value that merely contains the name is not the key.
        assert_eq!(
            find_key("(name: \"chain\", chain: 1)", 0, "chain"),
            Some(16)
        );
    }
}

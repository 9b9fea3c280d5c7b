//! How the fleet's messages write counts: in plain English, `1 robot`,
//! `3 robots`, `1 process`, `2 processes`.

/// `n` and `noun`, the noun in the plural unless `n` is 1.
pub fn count(n: u64, noun: &str) -> String {
    if n == 1 { format!("1 {noun}") } else { format!("{n} {}", plural(noun)) }
}

/// The plural of a regular English noun (or a phrase ending in one).
fn plural(noun: &str) -> String {
    if noun.ends_with('s') || noun.ends_with('x') || noun.ends_with("ch") || noun.ends_with("sh") {
        format!("{noun}es")
    } else {
        format!("{noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::count;

    #[test]
    fn counts_read_as_english() {
        assert_eq!(count(1, "robot"), "1 robot");
        assert_eq!(count(0, "robot"), "0 robots");
        assert_eq!(count(2, "process"), "2 processes");
        assert_eq!(count(1, "missed deadline"), "1 missed deadline");
        assert_eq!(count(5, "missed deadline"), "5 missed deadlines");
    }
}

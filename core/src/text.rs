//! How the fleet's messages are written: counts in plain English (`1 robot`,
//! `3 robots`, `1 process`, `2 processes`), and each line on stderr in one
//! piece.
//!
//! Every process of a fleet writes to the stderr its launcher gave it, one
//! pipe or terminal for all. Rust's stderr is unbuffered, so `eprintln!`
//! hands the kernel each piece of its format on its own, and a line of the
//! monitor's could be cut by a line of an agent's written at the same time.
//! [`say!`](crate::say) formats the whole line first and writes it with one
//! call, which the kernel keeps whole on a pipe up to `PIPE_BUF` (4096)
//! bytes.

use std::io::Write;

/// Write `line` and a newline to stderr with one call (see the module).
/// An error writing to stderr has nowhere to be told and is dropped.
pub fn say_line(line: std::fmt::Arguments) {
    let mut text = line.to_string();
    text.push('\n');
    let _ = std::io::stderr().lock().write_all(text.as_bytes());
}

/// `eprintln!` that writes its line with one call, so that no other
/// process's line can cut it: see [`text`](crate::text).
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::text::say_line(format_args!($($arg)*))
    };
}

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

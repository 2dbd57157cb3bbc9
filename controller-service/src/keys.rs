//! The key layout under a controller's prefix (default `brace/<robot>`).

/// Every key of one controller.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    /// The prefix.
    pub prefix: String,
    /// Joint states in (subscribed).
    pub state: String,
    /// Commands out (published).
    pub command: String,
    /// Lock-step request/reply (queryable).
    pub step: String,
    /// Configuration get/set (queryable).
    pub config: String,
    /// Reset (queryable).
    pub reset: String,
    /// External target pose (subscribed).
    pub reference: String,
    /// Measured wrench (subscribed).
    pub wrench: String,
    /// Status (published).
    pub status: String,
    /// Liveliness token.
    pub alive: String,
}

impl Keys {
    /// The keys under `prefix`.
    pub fn new(prefix: &str) -> Keys {
        let k = |s: &str| format!("{prefix}/{s}");
        Keys {
            prefix: prefix.to_string(),
            state: k("state"),
            command: k("command"),
            step: k("step"),
            config: k("config"),
            reset: k("reset"),
            reference: k("reference"),
            wrench: k("wrench"),
            status: k("status"),
            alive: k("alive"),
        }
    }
}

/// Checks a prefix: a canonical key expression without wildcards or `$` (`a/b/c`, chunks of
/// `[A-Za-z0-9_.-]`).
pub fn check_prefix(prefix: &str) -> Result<(), String> {
    if prefix.is_empty() || prefix.len() > 200 {
        return Err(format!("'{prefix}': expected 1 to 200 characters"));
    }
    for chunk in prefix.split('/') {
        if chunk.is_empty() || !chunk.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c)) {
            return Err(format!("'{prefix}': chunks between '/' must be non-empty and use only A-Z a-z 0-9 _ . -"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_and_prefix_rules() {
        let k = Keys::new("brace/sawyer");
        assert_eq!(k.state, "brace/sawyer/state");
        assert_eq!(k.alive, "brace/sawyer/alive");
        assert!(check_prefix("brace/sawyer-1").is_ok());
        for bad in ["", "brace/*", "brace//x", "brace/$x", "a/**", "/a", "a b"] {
            assert!(check_prefix(bad).is_err(), "{bad}");
        }
    }
}

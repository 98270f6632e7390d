//! The names by which a setting is chosen in a scenario file or from Python
//! (`side`, `objective`, `orientation`, `integrator`, `friction`, `velocity`, `profile`):
//! the [`Named`] trait, one parser with one message for all of them. Each enum's
//! names are written once, beside the enum (its `impl Named`); the list of every
//! named setting, which the binding exports so that Python asks for the names
//! instead of keeping its own lists, is [`crate::defaults::named_settings`].

/// An enum chosen by name.
pub trait Named: Sized + Copy + PartialEq + 'static {
    /// The setting, as messages name it.
    const FIELD: &'static str;
    /// Every value, in the order of [`Named::NAMES`].
    const VALUES: &'static [Self];
    /// The name of each value.
    const NAMES: &'static [&'static str];

    /// The value called `s`, or a message naming the setting and every allowed name.
    fn from_name(s: &str) -> Result<Self, String> {
        match Self::NAMES.iter().position(|n| *n == s) {
            Some(i) => Ok(Self::VALUES[i]),
            None => Err(format!("{} must be {}, got {s:?}", Self::FIELD, quoted_list(Self::NAMES))),
        }
    }

    /// The name of this value.
    fn name(self) -> &'static str {
        let i = Self::VALUES.iter().position(|v| *v == self).expect("every value is listed");
        Self::NAMES[i]
    }
}

/// "a", "b" or "c".
fn quoted_list(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    match q.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => q.concat(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Colour {
        Red,
        Green,
        Blue,
    }

    impl Named for Colour {
        const FIELD: &'static str = "colour";
        const VALUES: &'static [Self] = &[Colour::Red, Colour::Green, Colour::Blue];
        const NAMES: &'static [&'static str] = &["red", "green", "blue"];
    }

    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Only;

    impl Named for Only {
        const FIELD: &'static str = "only";
        const VALUES: &'static [Self] = &[Only];
        const NAMES: &'static [&'static str] = &["only"];
    }

    #[test]
    fn a_name_parses_to_its_value_and_back() {
        assert_eq!(Colour::from_name("green"), Ok(Colour::Green));
        assert_eq!(Colour::Blue.name(), "blue");
    }

    #[test]
    fn an_unknown_name_is_refused_with_every_allowed_one() {
        assert_eq!(
            Colour::from_name("pink").unwrap_err(),
            "colour must be \"red\", \"green\" or \"blue\", got \"pink\""
        );
        assert_eq!(Only::from_name("x").unwrap_err(), "only must be \"only\", got \"x\"");
    }
}

//! The one name table: each setting's variants carry their one external
//! name (the CLI's value, the JSON report's string, Python's keyword value),
//! a line of help, `Display` and `FromStr`, so that no front end spells a
//! name again.
//!
//! ```
//! use r4_infer::{Named, OutputActivation};
//! assert_eq!(OutputActivation::Softplus.to_string(), "softplus");
//! assert_eq!("tanh".parse::<OutputActivation>(), Ok(OutputActivation::Tanh));
//! let e = "cubic".parse::<OutputActivation>().unwrap_err();
//! assert_eq!(e.to_string(), "unknown output activation `cubic`; one of: linear, tanh, softplus");
//! assert_eq!(OutputActivation::NAMES, ["linear", "tanh", "softplus"]);
//! ```

use core::fmt;

/// A setting with named variants (see the [module](self)).
pub trait Named: Copy + Sized + 'static {
    /// What the setting is, in words (`output activation`).
    const WHAT: &'static str;
    /// Every variant, in the order front ends list them.
    const ALL: &'static [Self];
    /// Every variant's name, in the order of [`Self::ALL`].
    const NAMES: &'static [&'static str];
    /// The variant's one external name.
    fn name(self) -> &'static str;
    /// One line about the variant, for help texts.
    fn about(self) -> &'static str;
}

/// A name that is none of a setting's variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownName {
    /// What the setting is, in words.
    pub what: &'static str,
    /// The names it takes.
    pub names: &'static [&'static str],
    /// The name given, cut to its first 40 bytes (at a character boundary).
    given: ([u8; 40], usize),
}

impl UnknownName {
    /// The refusal of `given` for a setting `what` that takes `names`.
    pub fn new(what: &'static str, names: &'static [&'static str], given: &str) -> Self {
        let mut end = given.len().min(40);
        while !given.is_char_boundary(end) {
            end -= 1;
        }
        let mut buf = [0u8; 40];
        buf[..end].copy_from_slice(&given.as_bytes()[..end]);
        Self {
            what,
            names,
            given: (buf, end),
        }
    }

    /// The name given (its first 40 bytes).
    pub fn given(&self) -> &str {
        core::str::from_utf8(&self.given.0[..self.given.1]).unwrap_or("")
    }
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} `{}`; one of: ", self.what, self.given())?;
        for (i, n) in self.names.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(n)?;
        }
        Ok(())
    }
}

impl core::error::Error for UnknownName {}

/// Implements [`Named`], `Display`, `FromStr` and inherent `name` and
/// `about` for an enum from one list of `Variant => "name" (| "alias")*:
/// "about"` entries. Used by r4-infer and r4-train for every named setting.
#[doc(hidden)]
#[macro_export]
macro_rules! impl_names {
    ($ty:ident, $what:literal, [$($v:ident => $name:literal $(| $alias:literal)* : $about:literal),+ $(,)?]) => {
        impl $ty {
            /// The variant's one external name (the CLI's value, the JSON
            /// string, Python's keyword value).
            pub const fn name(self) -> &'static str {
                match self { $(Self::$v => $name,)+ }
            }
            /// One line about the variant, for help texts.
            pub const fn about(self) -> &'static str {
                match self { $(Self::$v => $about,)+ }
            }
        }
        impl $crate::Named for $ty {
            const WHAT: &'static str = $what;
            const ALL: &'static [Self] = &[$(Self::$v),+];
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn name(self) -> &'static str {
                $ty::name(self)
            }
            fn about(self) -> &'static str {
                $ty::about(self)
            }
        }
        impl core::fmt::Display for $ty {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }
        impl core::str::FromStr for $ty {
            type Err = $crate::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name $(| $alias)* => Ok(Self::$v),)+
                    _ => Err($crate::UnknownName::new(
                        $what,
                        <Self as $crate::Named>::NAMES,
                        s,
                    )),
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Activation, OutputActivation, SoftRankKind};

    fn round_trip<T: Named + core::str::FromStr + PartialEq + core::fmt::Debug>() {
        assert_eq!(T::ALL.len(), T::NAMES.len());
        for (&v, &n) in T::ALL.iter().zip(T::NAMES) {
            assert_eq!(v.name(), n);
            assert_eq!(n.parse::<T>().ok(), Some(v));
            assert!(!v.about().is_empty());
        }
    }

    #[test]
    fn every_name_parses_back_to_its_variant() {
        round_trip::<Activation>();
        round_trip::<OutputActivation>();
        round_trip::<SoftRankKind>();
    }

    #[test]
    fn a_long_unknown_name_is_cut_at_a_character_boundary() {
        let long = "é".repeat(30);
        let e = UnknownName::new("x", &["a"], &long);
        assert_eq!(e.given(), "é".repeat(20));
    }
}

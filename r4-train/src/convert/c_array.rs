//! A model file as a C array, for firmware without a file system (what
//! `xxd -i` writes, plus alignment and a length constant).
//!
//! ```
//! let c = r4_train::convert::c_array::encode(&[1, 2, 255], "reward_model")?;
//! assert!(c.contains("const unsigned char reward_model[3]"));
//! assert!(c.contains("0x01, 0x02, 0xff"));
//! assert!(c.contains("const size_t reward_model_len = 3;"));
//! # Ok::<(), r4_train::convert::c_array::NameError>(())
//! ```
//!
//! The array is 16-byte aligned (GCC, Clang and MSVC syntax), so
//! `r4_model_init` can borrow its floats in place.

use std::fmt::Write;

/// A name that is not a C identifier.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a C identifier (letters, digits and _, not starting with a digit)")]
pub struct NameError(pub String);

/// Whether `name` is a C identifier.
pub fn is_identifier(name: &str) -> bool {
    let mut c = name.chars();
    matches!(c.next(), Some(ch) if ch == '_' || ch.is_ascii_alphabetic())
        && c.all(|ch| ch == '_' || ch.is_ascii_alphanumeric())
}

/// `bytes` as a C source file defining `name` and `name_len`.
pub fn encode(bytes: &[u8], name: &str) -> Result<String, NameError> {
    if !is_identifier(name) {
        return Err(NameError(name.to_string()));
    }
    let mut s = String::with_capacity(bytes.len() * 6 + 512);
    let _ = writeln!(
        s,
        "/* An r4 reward model ({} bytes), written by `r4 export --format c-array`.\n   Load it with r4_model_from_bytes({name}, {name}_len, &model) or, without a heap,\n   r4_model_init({name}, {name}_len, storage, storage_size, &model). */",
        bytes.len()
    );
    s.push_str("#include <stddef.h>\n\n");
    s.push_str("#if defined(_MSC_VER)\n#define R4_MODEL_ALIGNED __declspec(align(16))\n#define R4_MODEL_ALIGNED_AFTER\n#elif defined(__GNUC__) || defined(__clang__)\n#define R4_MODEL_ALIGNED\n#define R4_MODEL_ALIGNED_AFTER __attribute__((aligned(16)))\n#else\n#define R4_MODEL_ALIGNED\n#define R4_MODEL_ALIGNED_AFTER\n#endif\n\n");
    let _ = writeln!(
        s,
        "R4_MODEL_ALIGNED const unsigned char {name}[{}] R4_MODEL_ALIGNED_AFTER = {{",
        bytes.len()
    );
    for chunk in bytes.chunks(12) {
        s.push_str("   ");
        for b in chunk {
            let _ = write!(s, " 0x{b:02x},");
        }
        s.push('\n');
    }
    if s.ends_with(",\n") {
        s.truncate(s.len() - 2);
        s.push('\n');
    }
    let _ = writeln!(s, "}};\nconst size_t {name}_len = {};", bytes.len());
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_round_trip_and_names_are_checked() {
        let bytes: Vec<u8> = (0..=255u8).chain(0..7).collect();
        let c = encode(&bytes, "m").unwrap();
        let body = &c[c.find("= {").unwrap() + 3..c.find("};").unwrap()];
        let back: Vec<u8> = body
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| u8::from_str_radix(s.trim_start_matches("0x"), 16).unwrap())
            .collect();
        assert_eq!(back, bytes);
        assert!(c.contains(&format!("const size_t m_len = {};", bytes.len())));
        for bad in ["", "1x", "a-b", "é"] {
            assert!(encode(&[1], bad).is_err(), "{bad}");
        }
        assert!(encode(&[], "_empty").is_ok());
    }
}

//! The `.npy` format, read with bounds: a header of at most
//! [`MAX_HEADER_BYTES`] (numpy's own reader refuses longer ones), numeric
//! dtypes only (no pickled objects), C or Fortran order, and a shape whose
//! element and byte counts are checked for overflow. Values stream out in
//! storage order, so an array is decoded straight into its destination.

use std::io::Read;

/// Longest header accepted (numpy's default `max_header_size`).
pub const MAX_HEADER_BYTES: usize = 10_000;

/// Most characters of file content quoted in an error message.
const QUOTE: usize = 80;

/// Element types the readers accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Float,
    Signed,
    Unsigned,
    Bool,
}

/// A numeric dtype: kind, byte order, item size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Dtype {
    pub kind: Kind,
    pub big_endian: bool,
    pub size: usize,
}

/// A parsed header.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Header {
    pub dtype: Dtype,
    pub fortran: bool,
    pub shape: Vec<u64>,
    /// Bytes of the preamble and header (where the data starts).
    pub header_bytes: u64,
    /// Number of elements (checked product of the shape).
    pub elements: u64,
}

impl Header {
    /// Bytes of the data (checked).
    pub fn data_bytes(&self) -> Option<u64> {
        self.elements.checked_mul(self.dtype.size as u64)
    }
}

/// `s` cut to [`QUOTE`] characters for an error message.
pub(crate) fn quote(s: &str) -> String {
    if s.chars().count() <= QUOTE {
        format!("{s:?}")
    } else {
        let head: String = s.chars().take(QUOTE).collect();
        format!("{head:?}… ({} characters in all)", s.chars().count())
    }
}

fn parse_dtype(descr: &str) -> Result<Dtype, String> {
    let bad = || {
        format!(
            "dtype {} is not supported (numeric dtypes only: float16/32/64, integers, bool)",
            quote(descr)
        )
    };
    let mut chars = descr.chars();
    let order = chars.next().ok_or_else(bad)?;
    let big_endian = match order {
        '<' | '|' | '=' => cfg!(target_endian = "big") && order == '=',
        '>' => true,
        _ => return Err(bad()),
    };
    let kind = match chars.next() {
        Some('f') => Kind::Float,
        Some('i') => Kind::Signed,
        Some('u') => Kind::Unsigned,
        Some('b') => Kind::Bool,
        _ => return Err(bad()),
    };
    let size: usize = chars.as_str().parse().map_err(|_| bad())?;
    let ok = match kind {
        Kind::Float => matches!(size, 4 | 8),
        Kind::Signed | Kind::Unsigned => matches!(size, 1 | 2 | 4 | 8),
        Kind::Bool => size == 1,
    };
    if !ok {
        return Err(bad());
    }
    Ok(Dtype {
        kind,
        big_endian,
        size,
    })
}

/// The value of `key` in a header dict (`'key': value,`), as text.
fn field<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("'{key}'");
    let at = dict.find(&pat)? + pat.len();
    let rest = dict[at..].trim_start().strip_prefix(':')?.trim_start();
    if let Some(r) = rest.strip_prefix('\'') {
        return r.find('\'').map(|e| &r[..e]);
    }
    if rest.starts_with('(') {
        return rest.find(')').map(|e| &rest[..=e]);
    }
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim())
}

fn parse_shape(s: &str) -> Result<Vec<u64>, String> {
    let inner = s
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("shape {} is not a tuple", quote(s)))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            p.trim_end_matches('L')
                .parse::<u64>()
                .map_err(|_| format!("shape {} holds a non-integer", quote(s)))
        })
        .collect()
}

/// Reads the preamble and header; refuses headers longer than
/// [`MAX_HEADER_BYTES`] before reading them.
pub(crate) fn read_header(r: &mut impl Read) -> Result<Header, String> {
    let mut pre = [0u8; 8];
    r.read_exact(&mut pre)
        .map_err(|e| format!("cannot read the npy preamble: {e}"))?;
    if &pre[..6] != b"\x93NUMPY" {
        return Err("not an npy array (bad magic)".into());
    }
    let (len, pre_len) = match pre[6] {
        1 => {
            let mut b = [0u8; 2];
            r.read_exact(&mut b)
                .map_err(|e| format!("cannot read the npy header length: {e}"))?;
            (u16::from_le_bytes(b) as usize, 10)
        }
        2 | 3 => {
            let mut b = [0u8; 4];
            r.read_exact(&mut b)
                .map_err(|e| format!("cannot read the npy header length: {e}"))?;
            (u32::from_le_bytes(b) as usize, 12)
        }
        v => return Err(format!("npy format version {v} is not supported")),
    };
    if len > MAX_HEADER_BYTES {
        return Err(format!(
            "npy header of {len} bytes exceeds the limit of {MAX_HEADER_BYTES}"
        ));
    }
    let mut text = vec![0u8; len];
    r.read_exact(&mut text)
        .map_err(|e| format!("cannot read the npy header: {e}"))?;
    let text = String::from_utf8_lossy(&text);
    let dict = text.trim();
    let descr = field(dict, "descr")
        .ok_or_else(|| format!("npy header without 'descr': {}", quote(dict)))?;
    let dtype = parse_dtype(descr)?;
    let fortran = match field(dict, "fortran_order") {
        Some("True") => true,
        Some("False") => false,
        _ => {
            return Err(format!(
                "npy header without 'fortran_order': {}",
                quote(dict)
            ));
        }
    };
    let shape = parse_shape(
        field(dict, "shape")
            .ok_or_else(|| format!("npy header without 'shape': {}", quote(dict)))?,
    )?;
    let elements = shape
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} has more elements than 64 bits count"))?;
    let h = Header {
        dtype,
        fortran,
        shape,
        header_bytes: (pre_len + len) as u64,
        elements,
    };
    h.data_bytes()
        .and_then(|b| b.checked_add(h.header_bytes))
        .ok_or_else(|| format!("shape {:?} has more bytes than 64 bits count", h.shape))?;
    Ok(h)
}

/// Values of an array in storage order, read in chunks.
pub(crate) struct Values<R> {
    r: R,
    dtype: Dtype,
    buf: Vec<u8>,
    pos: usize,
    len: usize,
    left: u64,
}

impl<R: Read> Values<R> {
    /// The `elements` values after the header of `h`, from `r`.
    pub fn new(r: R, h: &Header) -> Self {
        let chunk = (65536 / h.dtype.size) * h.dtype.size;
        Self {
            r,
            dtype: h.dtype,
            buf: vec![0u8; chunk],
            pos: 0,
            len: 0,
            left: h.elements,
        }
    }

    fn fill(&mut self) -> std::io::Result<()> {
        let want =
            (self.left.saturating_mul(self.dtype.size as u64)).min(self.buf.len() as u64) as usize;
        self.r.read_exact(&mut self.buf[..want])?;
        self.pos = 0;
        self.len = want;
        Ok(())
    }

    /// The next value as `f64` (exact for every integer below 2^53).
    #[inline]
    pub fn next_value(&mut self) -> std::io::Result<f64> {
        if self.left == 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "no more values",
            ));
        }
        if self.pos == self.len {
            self.fill()?;
        }
        let s = self.dtype.size;
        let mut b = [0u8; 8];
        b[..s].copy_from_slice(&self.buf[self.pos..self.pos + s]);
        if self.dtype.big_endian {
            b[..s].reverse();
        }
        self.pos += s;
        self.left -= 1;
        Ok(match (self.dtype.kind, s) {
            (Kind::Float, 4) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            (Kind::Float, _) => f64::from_le_bytes(b),
            (Kind::Signed, 1) => b[0] as i8 as f64,
            (Kind::Signed, 2) => i16::from_le_bytes([b[0], b[1]]) as f64,
            (Kind::Signed, 4) => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            (Kind::Signed, _) => i64::from_le_bytes(b) as f64,
            (Kind::Unsigned | Kind::Bool, _) => u64::from_le_bytes(b) as f64,
        })
    }

    /// The reader after the values (for checking that nothing follows).
    pub fn into_inner(self) -> R {
        self.r
    }
}

/// The `.npy` bytes (format 1.0, C order) of the little-endian values
/// `data` with dtype `descr` (`<f4`, `<f8`, `<i8`) and `shape`.
fn encode(descr: &str, shape: &[u64], data: impl Iterator<Item = u8>) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // numpy pads the header with spaces to a multiple of 64 bytes, then '\n'.
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(data);
    out
}

/// `f32` values as `.npy` bytes.
pub(crate) fn encode_f32(shape: &[u64], v: &[f32]) -> Vec<u8> {
    encode("<f4", shape, v.iter().flat_map(|x| x.to_le_bytes()))
}

/// `f64` values as `.npy` bytes.
pub(crate) fn encode_f64(shape: &[u64], v: &[f64]) -> Vec<u8> {
    encode("<f8", shape, v.iter().flat_map(|x| x.to_le_bytes()))
}

/// `i64` values as `.npy` bytes.
pub(crate) fn encode_i64(shape: &[u64], v: &[i64]) -> Vec<u8> {
    encode("<i8", shape, v.iter().flat_map(|x| x.to_le_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let dict = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        out.extend_from_slice(dict.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn headers_and_values_of_every_numeric_dtype() {
        let b = npy("<f4", false, "(2,)", &[0, 0, 128, 63, 0, 0, 0, 192]);
        let mut r = &b[..];
        let h = read_header(&mut r).unwrap();
        assert_eq!(
            (h.shape.clone(), h.elements, h.fortran),
            (vec![2], 2, false)
        );
        let mut v = Values::new(r, &h);
        assert_eq!(v.next_value().unwrap(), 1.0);
        assert_eq!(v.next_value().unwrap(), -2.0);
        assert!(v.next_value().is_err());
        let b = npy(">i2", true, "(1, 1)", &[0xff, 0xfe]);
        let mut r = &b[..];
        let h = read_header(&mut r).unwrap();
        assert!(h.fortran);
        assert_eq!(Values::new(r, &h).next_value().unwrap(), -2.0);
        let b = npy("|u1", false, "()", &[200]);
        let mut r = &b[..];
        let h = read_header(&mut r).unwrap();
        assert_eq!(h.elements, 1);
        assert_eq!(Values::new(r, &h).next_value().unwrap(), 200.0);
    }

    #[test]
    fn bad_headers_are_refused_without_reading_them() {
        for (descr, shape) in [
            ("|O", "(2,)"),
            ("<c8", "(2,)"),
            ("<f2", "(1,)"),
            ("<f4", "(a,)"),
        ] {
            let b = npy(descr, false, shape, &[]);
            assert!(read_header(&mut &b[..]).is_err(), "{descr} {shape}");
        }
        let huge = npy("<f4", false, "(4294967296, 4294967296, 2)", &[]);
        assert!(read_header(&mut &huge[..]).unwrap_err().contains("64 bits"));
        // A v2 header claiming 4 GiB is refused from its length alone.
        let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
        v2.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(read_header(&mut &v2[..]).unwrap_err().contains("exceeds"));
        let b = encode_f64(&[2, 1], &[1.5, -3.0]);
        let mut r = &b[..];
        let h = read_header(&mut r).unwrap();
        assert_eq!((h.shape.clone(), h.header_bytes % 64), (vec![2, 1], 0));
        let mut v = Values::new(r, &h);
        assert_eq!(
            (v.next_value().unwrap(), v.next_value().unwrap()),
            (1.5, -3.0)
        );
        let long = "x".repeat(5000);
        assert!(quote(&long).len() < 200);
    }
}

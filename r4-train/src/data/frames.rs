//! The `frames` array of an `.npz` file: one RGB image per step, read with
//! the same bounded work as the rest of the archive.

use std::fs::File;
use std::path::Path;

use super::DataError;
use super::npz::{array, read_values};

/// Video frames of every trajectory: `frames [N, H, height, width, 3]`
/// uint8 RGB, C order (what a rendering rollout collector stores).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frames {
    /// Trajectories.
    pub n: usize,
    /// Frames per trajectory (the horizon).
    pub horizon: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// Frame width in pixels.
    pub width: usize,
    /// `n × horizon × height × width × 3` bytes.
    pub rgb: Vec<u8>,
}

impl Frames {
    /// Frame `t` of trajectory `i` (`height × width × 3` bytes), if it exists.
    pub fn frame(&self, i: usize, t: usize) -> Option<&[u8]> {
        if i >= self.n || t >= self.horizon {
            return None;
        }
        let size = self.height * self.width * 3;
        let at = (i * self.horizon + t) * size;
        self.rgb.get(at..at + size)
    }
}

/// Reads the `frames` array of the NPZ at `path`, if it has one, within
/// `max_bytes` of decoded data. It must be uint8 of shape `[N, H, h, w, 3]`
/// in C order.
///
/// ```
/// let (ds, th) = r4_train::sim::arm::generate(4, 2, 0);
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("d.npz");
/// r4_train::data::write_dataset_npz(&p, &ds, &th)?;
/// assert!(r4_train::data::read_frames(&p, 1 << 20)?.is_none());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_frames(path: &Path, max_bytes: u64) -> Result<Option<Frames>, DataError> {
    let file = File::open(path).map_err(|e| DataError::new(path, e.to_string()))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| DataError::new(path, format!("not an .npz (zip) archive: {e}")))?;
    let Some(a) = array(&mut zip, path, &["frames"])? else {
        return Ok(None);
    };
    let bad = |m: String| DataError::new(path, format!("array \"frames\": {m}"));
    if a.h.dtype.size != 1 || !matches!(a.h.dtype.kind, super::npy::Kind::Unsigned) {
        return Err(bad("must be uint8 RGB frames".into()));
    }
    let [n, h, height, width, 3] = a.h.shape[..] else {
        return Err(bad(format!(
            "shape {:?}, expected [N, H, height, width, 3]",
            a.h.shape
        )));
    };
    if a.h.fortran {
        return Err(bad("Fortran order is not supported for frames".into()));
    }
    if a.h.elements > max_bytes {
        return Err(bad(format!(
            "{} bytes, more than the input limit of {max_bytes} (raise it with --max-input-bytes)",
            a.h.elements
        )));
    }
    let mut rgb = vec![0u8; a.h.elements as usize];
    read_values(&mut zip, path, &a, |v| {
        for x in rgb.iter_mut() {
            *x = v.next_value()? as u8;
        }
        Ok(())
    })?;
    Ok(Some(Frames {
        n: n as usize,
        horizon: h as usize,
        height: height as usize,
        width: width as usize,
        rgb,
    }))
}

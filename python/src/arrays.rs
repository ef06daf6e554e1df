//! numpy inputs: float32 or float64 (integers and booleans are read as
//! float64, as the file loaders read them), any memory layout, borrowed when
//! they already are C-contiguous float32 and copied (once) otherwise.

use std::borrow::Cow;

use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::data;

/// A float array argument.
pub enum Floats<'py> {
    /// float32.
    F32(PyReadonlyArrayDyn<'py, f32>),
    /// float64 (converted to float32 as the CLI converts `.npy` files).
    F64(PyReadonlyArrayDyn<'py, f64>),
}

/// A float array with its name (for messages) and shape.
pub struct Input<'py> {
    arr: Floats<'py>,
    /// Its shape.
    pub shape: Vec<usize>,
}

/// `numpy.asarray(obj)` unless it already is an array; ragged or otherwise
/// unconvertible input is an `r4.DataError`.
pub fn as_array<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        return Ok(a.clone());
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    match np.call_method1("asarray", (obj,)) {
        Ok(a) => Ok(a.cast_into::<PyUntypedArray>()?),
        Err(e) => Err(data(format!("`{what}` is not an array of numbers: {e}"))),
    }
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype()
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into())
}

impl<'py> Input<'py> {
    /// Reads `obj` as a float32 or float64 array (integers are refused: a
    /// reward's inputs are measurements, and an integer array there is
    /// usually a mistake).
    pub fn extract(obj: &Bound<'py, PyAny>, what: &'static str) -> PyResult<Self> {
        Self::read(obj, what, false)
    }

    /// Reads `obj` as numbers: float32 or float64, or integers and booleans
    /// read as float64 as the file loaders read them (a dataset's arrays).
    pub fn extract_numbers(obj: &Bound<'py, PyAny>, what: &'static str) -> PyResult<Self> {
        Self::read(obj, what, true)
    }

    fn read(obj: &Bound<'py, PyAny>, what: &'static str, ints: bool) -> PyResult<Self> {
        let a = as_array(obj, what)?;
        let shape = a.shape().to_vec();
        let arr = if let Ok(x) = a.cast::<PyArrayDyn<f32>>() {
            Floats::F32(
                x.try_readonly()
                    .map_err(|e| data(format!("`{what}`: {e}")))?,
            )
        } else if let Ok(x) = a.cast::<PyArrayDyn<f64>>() {
            Floats::F64(
                x.try_readonly()
                    .map_err(|e| data(format!("`{what}`: {e}")))?,
            )
        } else if ints && matches!(a.dtype().kind(), b'i' | b'u' | b'b') {
            // Integers and booleans, as the file loaders read them: as
            // float64 first, then float32 like any float64 input.
            let f = a
                .call_method1("astype", ("float64",))
                .and_then(|f| Ok(f.cast_into::<PyArrayDyn<f64>>()?))
                .map_err(|e| data(format!("`{what}`: {e}")))?;
            Floats::F64(
                f.try_readonly()
                    .map_err(|e| data(format!("`{what}`: {e}")))?,
            )
        } else {
            return Err(data(format!(
                "`{what}` has dtype {}; expected {} (convert with .astype(numpy.float32))",
                dtype_name(&a),
                if ints {
                    "float32, float64, integers or booleans"
                } else {
                    "float32 or float64"
                }
            )));
        };
        Ok(Self { arr, shape })
    }

    /// Number of dimensions.
    pub fn ndim(&self) -> usize {
        self.shape.len()
    }

    /// The values in C order as float32: borrowed when the array is
    /// C-contiguous float32, else converted (in parallel for large arrays).
    pub fn values(&self) -> Cow<'_, [f32]> {
        match &self.arr {
            // `as_slice` also accepts Fortran order: only C order is borrowed.
            Floats::F32(a) if a.is_c_contiguous() => match a.as_slice() {
                Ok(s) => Cow::Borrowed(s),
                Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
            },
            Floats::F32(a) => Cow::Owned(convert(a.as_array(), |v| v)),
            Floats::F64(a) if a.is_c_contiguous() => match a.as_slice() {
                Ok(s) => Cow::Owned(convert_slice(s)),
                Err(_) => Cow::Owned(convert(a.as_array(), |v| v as f32)),
            },
            Floats::F64(a) => Cow::Owned(convert(a.as_array(), |v| v as f32)),
        }
    }

    /// The values in C order as float64 (exact for both dtypes).
    pub fn values_f64(&self) -> Vec<f64> {
        match &self.arr {
            Floats::F32(a) => a.as_array().iter().map(|&v| v as f64).collect(),
            Floats::F64(a) => a.as_array().iter().copied().collect(),
        }
    }
}

/// An integer array argument as `i64` values with its shape (any integer
/// dtype; floats, booleans and objects are refused).
pub fn ints(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<i64>, Vec<usize>)> {
    let a = as_array(obj, what)?;
    let kind = a.dtype().kind();
    if kind != b'i' && kind != b'u' {
        return Err(data(format!(
            "`{what}` has dtype {}; expected integers",
            dtype_name(&a)
        )));
    }
    let shape = a.shape().to_vec();
    let conv = a.call_method1("astype", ("int64",))?;
    let x = conv.cast::<PyArrayDyn<i64>>()?.readonly();
    Ok((x.as_array().iter().copied().collect(), shape))
}

/// `index` of a C-ordered array of `shape` as `name[i, j, k]`.
pub fn position(name: &str, shape: &[usize], mut index: usize) -> String {
    let mut idx = vec![0usize; shape.len()];
    for (d, &n) in shape.iter().enumerate().rev() {
        if n > 0 {
            idx[d] = index % n;
            index /= n;
        }
    }
    let parts: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
    format!("{name}[{}]", parts.join(", "))
}

/// Refuses NaN and infinite values, naming the first one's position.
pub fn check_finite(name: &str, shape: &[usize], values: &[f32]) -> PyResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(data(format!(
            "{} is {}; inputs must be finite",
            position(name, shape, i),
            values[i]
        ))),
    }
}

/// `shape` without its last axis, formatted as `(a, b)`.
pub fn fmt_shape(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(|i| i.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// Values below which a conversion runs on the calling thread.
const PARALLEL_VALUES: usize = 1 << 20;

fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// A contiguous float64 slice as float32, in parallel for large slices.
fn convert_slice(s: &[f64]) -> Vec<f32> {
    let mut out = vec![0.0f32; s.len()];
    if s.len() < PARALLEL_VALUES || threads() == 1 {
        out.iter_mut().zip(s).for_each(|(o, &v)| *o = v as f32);
        return out;
    }
    let chunk = s.len().div_ceil(threads());
    std::thread::scope(|sc| {
        for (o, i) in out.chunks_mut(chunk).zip(s.chunks(chunk)) {
            sc.spawn(move || o.iter_mut().zip(i).for_each(|(o, &v)| *o = v as f32));
        }
    });
    out
}

/// Any strided array in C order as float32, split over the first axis in
/// parallel for large arrays.
fn convert<T: Copy + Sync>(a: ndarray::ArrayViewD<'_, T>, f: impl Fn(T) -> f32 + Sync) -> Vec<f32> {
    let n = a.len();
    let mut out = vec![0.0f32; n];
    if n < PARALLEL_VALUES || threads() == 1 || a.ndim() == 0 || a.shape()[0] < 2 {
        out.iter_mut().zip(a.iter()).for_each(|(o, &v)| *o = f(v));
        return out;
    }
    let rows = a.shape()[0];
    let per_row = n / rows;
    let chunk_rows = rows.div_ceil(threads());
    std::thread::scope(|sc| {
        let f = &f;
        for (o, part) in out
            .chunks_mut(chunk_rows * per_row)
            .zip(a.axis_chunks_iter(ndarray::Axis(0), chunk_rows))
        {
            sc.spawn(move || o.iter_mut().zip(part.iter()).for_each(|(o, &v)| *o = f(v)));
        }
    });
    out
}

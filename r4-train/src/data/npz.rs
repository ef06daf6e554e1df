//! Reading `.npz` files (see [the data module](super)).

use std::io::{Read, Seek};
use std::path::Path;

use super::{DataError, Dataset};

fn read_array<R: Read + Seek>(
    npz: &mut npyz::npz::NpzArchive<R>,
    file: &Path,
    name: &str,
) -> Result<Option<(Vec<u64>, NumArray)>, DataError> {
    let arr = npz
        .by_name(name)
        .map_err(|e| DataError::new(file, format!("cannot read array {name:?}: {e}")))?;
    let Some(arr) = arr else { return Ok(None) };
    let shape = arr.shape().to_vec();
    let bad = |e: std::io::Error| DataError::new(file, format!("cannot read array {name:?}: {e}"));
    let arr = match arr.try_data::<f32>() {
        Ok(r) => {
            return Ok(Some((
                shape,
                NumArray::F(r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<f64>() {
        Ok(r) => {
            let v: Vec<f64> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((shape, NumArray::D(v))));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<i64>() {
        Ok(r) => {
            return Ok(Some((
                shape,
                NumArray::I(r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<i32>() {
        Ok(r) => {
            let v: Vec<i32> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((
                shape,
                NumArray::I(v.into_iter().map(i64::from).collect()),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<u8>() {
        Ok(r) => {
            let v: Vec<u8> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((
                shape,
                NumArray::I(v.into_iter().map(i64::from).collect()),
            )));
        }
        Err(a) => a,
    };
    Err(DataError::new(
        file,
        format!(
            "array {name:?} has unsupported dtype {}",
            arr.dtype().descr()
        ),
    ))
}

enum NumArray {
    F(Vec<f32>),
    D(Vec<f64>),
    I(Vec<i64>),
}

impl NumArray {
    fn floats(self) -> Vec<f32> {
        match self {
            Self::F(v) => v,
            Self::D(v) => v.into_iter().map(|x| x as f32).collect(),
            Self::I(v) => v.into_iter().map(|x| x as f32).collect(),
        }
    }
    fn doubles(self) -> Vec<f64> {
        match self {
            Self::F(v) => v.into_iter().map(f64::from).collect(),
            Self::D(v) => v,
            Self::I(v) => v.into_iter().map(|x| x as f64).collect(),
        }
    }
    fn ints(self, file: &Path, name: &str) -> Result<Vec<i64>, DataError> {
        match self {
            Self::I(v) => Ok(v),
            Self::F(v) => v
                .into_iter()
                .map(|x| float_to_int(x as f64, file, name))
                .collect(),
            Self::D(v) => v.into_iter().map(|x| float_to_int(x, file, name)).collect(),
        }
    }
}

fn float_to_int(x: f64, file: &Path, name: &str) -> Result<i64, DataError> {
    if x.is_finite() && x.fract() == 0.0 {
        Ok(x as i64)
    } else {
        Err(DataError::new(
            file,
            format!("array {name:?} holds {x}, not an integer"),
        ))
    }
}

/// Loads an `.npz` file (see [the module docs](self)).
pub fn load_npz(path: &Path) -> Result<Dataset, DataError> {
    let mut npz = npyz::npz::NpzArchive::open(path)
        .map_err(|e| DataError::new(path, format!("cannot open as npz: {e}")))?;
    let (oshape, obs) = read_array(&mut npz, path, "obs")?
        .ok_or_else(|| DataError::new(path, "missing array \"obs\""))?;
    if oshape.len() != 3 {
        return Err(DataError::new(
            path,
            format!("obs must be [N, H, obs_dim], has shape {oshape:?}"),
        ));
    }
    let (n, h, od) = (oshape[0] as usize, oshape[1] as usize, oshape[2] as usize);
    let obs = obs.floats();
    let (ad, act) = match read_array(&mut npz, path, "act")? {
        None => (0, Vec::new()),
        Some((s, a)) => {
            if s.len() != 3 || s[0] as usize != n || s[1] as usize != h {
                return Err(DataError::new(
                    path,
                    format!(
                        "act must be [N, H, act_dim] = [{n}, {h}, _] like obs, has shape {s:?}"
                    ),
                ));
            }
            (s[2] as usize, a.floats())
        }
    };
    let (rshape, ratings) = read_array(&mut npz, path, "rating")?
        .ok_or_else(|| DataError::new(path, "missing array \"rating\""))?;
    if rshape != [n as u64] {
        return Err(DataError::new(
            path,
            format!("rating must have shape [{n}], has {rshape:?}"),
        ));
    }
    let ratings = ratings.ints(path, "rating")?;
    let lens = match read_array(&mut npz, path, "len")? {
        None => vec![h as i64; n],
        Some((s, l)) => {
            if s != [n as u64] {
                return Err(DataError::new(
                    path,
                    format!("len must have shape [{n}], has {s:?}"),
                ));
            }
            l.ints(path, "len")?
        }
    };
    let tr = match read_array(&mut npz, path, "true_return")? {
        None => None,
        Some((s, t)) => {
            if s != [n as u64] {
                return Err(DataError::new(
                    path,
                    format!("true_return must have shape [{n}], has {s:?}"),
                ));
            }
            Some(t.doubles())
        }
    };
    if n == 0 {
        return Err(DataError::new(path, "no trajectories"));
    }
    if od == 0 {
        return Err(DataError::new(path, "obs_dim is 0"));
    }
    let mut trajs = Vec::with_capacity(n);
    for i in 0..n {
        let len = lens[i];
        if len < 1 || len as usize > h {
            return Err(
                DataError::new(path, format!("length {len} out of range 1..={h}")).at(i, None),
            );
        }
        let len = len as usize;
        let o = obs[i * h * od..(i * h + len) * od].to_vec();
        let a = if ad > 0 {
            act[i * h * ad..(i * h + len) * ad].to_vec()
        } else {
            Vec::new()
        };
        trajs.push((o, a, ratings[i], tr.as_ref().map(|t| t[i])));
    }
    let mut ds = Dataset::from_trajectories(path, od, ad, trajs)?;
    ds.horizon = h;
    Ok(ds)
}

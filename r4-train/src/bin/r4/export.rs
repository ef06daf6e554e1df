//! `r4 export`: a model file as ONNX, a C array or numpy weights.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use r4_train::convert::{c_array, onnx, weights_npz};

use crate::common::{check_io, load_model};

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum Format {
    /// ONNX (opset 13): inputs `obs` [N, obs_dim] and `act` [N, act_dim], output `reward` [N].
    Onnx,
    /// The model file's bytes as a C array with its length (like `xxd -i`), 16-byte aligned.
    CArray,
    /// The weights as numpy arrays (mean, inv_std, m{k}_w{l}, m{k}_b{l}, output_scale, ...).
    Npz,
}

#[derive(Args)]
pub struct ExportArgs {
    /// The model file.
    #[arg(long)]
    model: PathBuf,
    /// What to write.
    #[arg(long, value_enum)]
    format: Format,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// The C array's name (c-array) [default: r4_model].
    #[arg(long, default_value = "r4_model")]
    name: String,
}

/// `r4 export`.
pub fn run(a: ExportArgs) -> Result<()> {
    check_io(
        &[("--model", a.model.as_path())],
        &[("--out", a.out.as_path())],
    )?;
    let owned = load_model(&a.model)?;
    let m = owned.model();
    let write = |bytes: &[u8]| {
        r4_infer::write_atomic(&a.out, |f| std::io::Write::write_all(f, bytes))
            .with_context(|| format!("cannot write {}", a.out.display()))
    };
    match a.format {
        Format::Onnx => write(&onnx::encode(&m)?)?,
        Format::CArray => {
            let bytes = r4_infer::read_model_file(&a.model)?;
            write(c_array::encode(&bytes, &a.name)?.as_bytes())?
        }
        Format::Npz => {
            weights_npz(&m, &a.out).with_context(|| format!("cannot write {}", a.out.display()))?
        }
    }
    let what = match a.format {
        Format::Onnx => "ONNX",
        Format::CArray => "C array",
        Format::Npz => "numpy weights",
    };
    println!(
        "wrote {} ({what} of {})",
        a.out.display(),
        a.model.display()
    );
    Ok(())
}

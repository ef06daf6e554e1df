//! What an experiment runs on (tasks) and with what (methods).

use std::path::{Path, PathBuf};

use r4_infer::SoftRankKind;

use super::ExperimentError;
use crate::data::Dataset;
use crate::train::{Loss, SINKHORN_EPS, TrainConfig};

/// A train/test pair.
#[derive(Debug, Clone)]
pub struct Task {
    /// Name (file stem or `arm`).
    pub name: String,
    /// Training data.
    pub train: Dataset,
    /// Test data (needs true returns).
    pub test: Dataset,
}

impl Task {
    /// The built-in arm: 400 training and 300 test rollouts in 4 classes.
    pub fn arm(seed: u64) -> Self {
        Self::arm_sized(400, 300, seed)
    }

    /// The built-in arm with the given sizes.
    pub fn arm_sized(train: usize, test: usize, seed: u64) -> Self {
        Self {
            name: "arm".into(),
            train: crate::sim::arm::generate(train, 4, seed).0,
            test: crate::sim::arm::generate(test, 4, seed.wrapping_add(1000)).0,
        }
    }

    /// Every `NAME_train.npz` with a `NAME_test.npz` beside it in `dir`,
    /// sorted by name.
    pub fn from_dir(dir: &Path) -> Result<Vec<Self>, ExperimentError> {
        let rd = std::fs::read_dir(dir).map_err(|e| ExperimentError::io(dir, e))?;
        let mut names: Vec<String> = rd
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                e.file_name()
                    .to_str()
                    .and_then(|n| n.strip_suffix("_train.npz"))
                    .map(str::to_owned)
            })
            .filter(|n| dir.join(format!("{n}_test.npz")).exists())
            .collect();
        names.sort();
        if names.is_empty() {
            return Err(ExperimentError::NoPairs {
                dir: dir.to_path_buf(),
            });
        }
        names
            .into_iter()
            .map(|n| {
                let load = |p: PathBuf| Dataset::load(&p);
                Ok(Self {
                    train: load(dir.join(format!("{n}_train.npz")))?,
                    test: load(dir.join(format!("{n}_test.npz")))?,
                    name: n,
                })
            })
            .collect()
    }
}

/// A named training configuration.
#[derive(Debug, Clone)]
pub struct Method {
    /// Name in the CSV and plots.
    pub name: String,
    /// Its settings (seed and threads are set per run; every method built
    /// from one base has the base's ensemble size, so ensembles are compared
    /// with ensembles).
    pub cfg: TrainConfig,
}

impl Method {
    /// R4 with the PAV L2 soft rank (the paper's recipe).
    pub fn r4_pav(base: &TrainConfig) -> Self {
        Self {
            name: "r4-pav".into(),
            cfg: TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                ..base.clone()
            },
        }
    }

    /// R4 with the paper's offline network (`models/mini.py` of IRLL/R4: one
    /// hidden layer of 5 ReLU units).
    pub fn r4_mini(base: &TrainConfig) -> Self {
        Self {
            name: "r4-mini".into(),
            cfg: TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                hidden: vec![5],
                ..base.clone()
            },
        }
    }

    /// R4 with the Sinkhorn soft rank, ε = [`SINKHORN_EPS`].
    pub fn r4_sinkhorn(base: &TrainConfig) -> Self {
        Self {
            name: "r4-sinkhorn".into(),
            cfg: TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::Sinkhorn,
                eps: SINKHORN_EPS,
                ..base.clone()
            },
        }
    }

    /// The RbRL baseline.
    pub fn rbrl(base: &TrainConfig) -> Self {
        Self {
            name: "rbrl".into(),
            cfg: TrainConfig {
                loss: Loss::Rbrl,
                ..base.clone()
            },
        }
    }

    /// The RbRL variant with boundaries fixed at the class shares.
    pub fn rbrl_fixed(base: &TrainConfig) -> Self {
        Self {
            name: "rbrl-fixed".into(),
            cfg: TrainConfig {
                loss: Loss::RbrlFixed,
                ..base.clone()
            },
        }
    }

    /// The Bradley–Terry baseline.
    pub fn bt(base: &TrainConfig) -> Self {
        Self {
            name: "bt".into(),
            cfg: TrainConfig {
                loss: Loss::BradleyTerry,
                ..base.clone()
            },
        }
    }
}

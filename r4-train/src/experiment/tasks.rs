//! What an experiment runs on (tasks) and with what (methods).

use std::path::{Path, PathBuf};

use r4_infer::{OutputActivation, SoftRankKind};

use super::ExperimentError;
use crate::data::Dataset;
use crate::fit::Recipe;
use crate::train::{
    Knob, Loss, SINKHORN_EPS, Search, TrainConfig, VALIDATION_FRAC, WithinClass, output_candidates,
    search_cfg, valid_outputs,
};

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

/// A named recipe, as the experiments run it: the [`Recipe`] `r4 train`
/// would fit (its training settings, and for the `-l2-tuned`, `-l2-pooled`
/// and `-joint` methods its λ search), plus the experiments' own choices:
/// ε per run (`-tuned`) and one choice per task pooled over the seeds.
#[derive(Debug, Clone)]
pub struct Method {
    /// Name in the CSV and plots.
    pub name: String,
    /// What each run fits. Its training settings (seed and threads are set
    /// per run; every method built from one base has the base's ensemble
    /// size, so ensembles are compared with ensembles) and its λ search: the
    /// grid, the members of each validation training and the output
    /// activations chosen with λ (the earlier output, then the earlier λ, of
    /// equals). A run scores it on its own validation split (made by its
    /// seed; the search's `splits` and `fallback` are not used), or with
    /// [`Method::per_task`] on every seed's split pooled.
    pub recipe: Recipe,
    /// `-tuned`: ε chosen per run from this grid on the run's validation
    /// split ([`super::choose`]).
    pub eps_search: Option<EpsSearch>,
    /// With a search: choose once per task (and swept value) instead of per
    /// run, from the validation accuracies averaged over every seed's split
    /// (each seed holds out its own class-stratified 20% and initialises its
    /// own candidates), so that every seed trains with the one setting. The
    /// average over the seeds' splits varies less than one split's choice.
    pub per_task: bool,
}

/// An ε search of a `-tuned` method.
#[derive(Debug, Clone, PartialEq)]
pub struct EpsSearch {
    /// The candidates.
    pub grid: Vec<f64>,
    /// Members of each validation training (`None`: the method's own).
    pub members: Option<usize>,
}

/// The λ search of an experiment method over `grid`: scored on each run's
/// own split, with the training's members, no output choice, no halving;
/// an output choice ([`Method::joint`]) is scored on any data, as the
/// experiments of `docs/experiments.md` ran it.
fn l2_search(grid: &[f64]) -> Search {
    Search {
        outputs_on_equal_lengths: true,
        grid: grid.to_vec(),
        splits: std::num::NonZeroUsize::MIN,
        members: None,
        fallback: None,
        outputs: Vec::new(),
        budget: 1.0,
        margin: 0.0,
        keep: 0,
    }
}

impl Method {
    /// The method's training settings (`recipe.train`).
    pub fn cfg(&self) -> &TrainConfig {
        &self.recipe.train
    }

    /// The setting this method chooses on validation splits and its grid:
    /// ε for `-tuned`, λ for a recipe with a search; `None` when fixed.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// use r4_train::train::{Knob, TrainConfig};
    /// let m = Method::bt(&TrainConfig::paper()).tuned_l2(&[0.0, 1e-3]);
    /// assert_eq!(m.chooses(), Some((Knob::L2, &[0.0, 1e-3][..])));
    /// assert_eq!(Method::bt(&TrainConfig::paper()).chooses(), None);
    /// ```
    pub fn chooses(&self) -> Option<(Knob, &[f64])> {
        match (&self.eps_search, &self.recipe.search) {
            (Some(e), _) => Some((Knob::Eps, e.grid.as_slice())),
            (None, Some(s)) => Some((Knob::L2, s.grid.as_slice())),
            (None, None) => None,
        }
    }

    /// The output activations chosen jointly with λ (empty: the recipe's
    /// own output, not searched).
    pub fn outputs(&self) -> &[OutputActivation] {
        self.recipe
            .search
            .as_ref()
            .map_or(&[], |s| s.outputs.as_slice())
    }

    /// The ensemble members of each validation training (`None`: the
    /// method's own).
    pub fn search_members(&self) -> Option<usize> {
        match (&self.eps_search, &self.recipe.search) {
            (Some(e), _) => e.members,
            (None, Some(s)) => s.members,
            (None, None) => None,
        }
    }

    /// The same method with ε chosen per run from `grid` on a validation
    /// split of the training data; the name gains `-tuned`.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// let m = Method::r4_pav(&r4_train::train::TrainConfig::paper()).tuned(&[0.3, 1.0, 3.0]);
    /// assert_eq!(m.name, "r4-pav-tuned");
    /// ```
    pub fn tuned(mut self, grid: &[f64]) -> Self {
        self.name += "-tuned";
        self.eps_search = Some(EpsSearch {
            grid: grid.to_vec(),
            members: None,
        });
        self
    }
    /// The same method with its L2 penalty λ chosen per run from `grid` on a
    /// validation split of the training data; the name gains `-l2-tuned`.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// let m = Method::bt(&r4_train::train::TrainConfig::paper()).tuned_l2(&[0.0, 1e-3]);
    /// assert_eq!(m.name, "bt-l2-tuned");
    /// assert_eq!(m.recipe.search.unwrap().grid, [0.0, 1e-3]);
    /// ```
    pub fn tuned_l2(mut self, grid: &[f64]) -> Self {
        self.name += "-l2-tuned";
        self.recipe.search = Some(l2_search(grid));
        self
    }

    /// The same method with its L2 penalty λ chosen once per task from
    /// `grid`, on the validation accuracies averaged over the seeds' splits
    /// ([`Method::per_task`]); the name gains `-l2-pooled`.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// let m = Method::r4_pav(&r4_train::train::TrainConfig::paper()).pooled_l2(&[1e-2, 1e-1]);
    /// assert_eq!(m.name, "r4-pav-l2-pooled");
    /// assert!(m.per_task);
    /// ```
    pub fn pooled_l2(mut self, grid: &[f64]) -> Self {
        self.name += "-l2-pooled";
        self.recipe.search = Some(l2_search(grid));
        self.per_task = true;
        self
    }

    /// The same method with its output activation and L2 penalty chosen
    /// together once per task, from `outputs` × `grid`, on the validation
    /// accuracies averaged over the seeds' splits: the choice `r4 train`
    /// makes by default ([`Search`] with `outputs`) when its splits are the
    /// seeds' ones. The name gains `-joint`.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// use r4_train::train::{Knob, OUTPUT_CHOICES};
    /// let m = Method::r4_bt(&r4_train::train::TrainConfig::paper()).joint(&[1e-2, 1e-1], &OUTPUT_CHOICES);
    /// assert_eq!(m.name, "r4-bt-joint");
    /// assert_eq!((m.chooses(), m.per_task), (Some((Knob::L2, &[1e-2, 1e-1][..])), true));
    /// assert_eq!(m.outputs(), OUTPUT_CHOICES);
    /// ```
    pub fn joint(mut self, grid: &[f64], outputs: &[OutputActivation]) -> Self {
        self.name += "-joint";
        self.recipe.search = Some(Search {
            outputs: outputs.to_vec(),
            ..l2_search(grid)
        });
        self.per_task = true;
        self
    }

    /// The output activations a search of this method scores, in order:
    /// [`Method::outputs`], or `None` alone (`cfg`'s output) when it is
    /// empty.
    pub(crate) fn output_candidates(&self) -> Vec<Option<OutputActivation>> {
        output_candidates(self.outputs())
    }

    /// Refuses outputs that cannot be searched (one listed twice).
    pub(crate) fn check_outputs(&self) -> Result<(), ExperimentError> {
        if valid_outputs(self.outputs()) {
            return Ok(());
        }
        Err(ExperimentError::Outputs {
            method: self.name.clone(),
            why: "an output activation is listed twice",
        })
    }

    /// A method with fixed settings.
    fn untuned(name: &str, cfg: TrainConfig) -> Self {
        Self {
            name: name.into(),
            recipe: Recipe::fixed(cfg),
            eps_search: None,
            per_task: false,
        }
    }

    /// The configuration of this method's validation trainings: `cfg` with
    /// [`Method::search_members`] members when set.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// use r4_train::train::TrainConfig;
    /// let m = Method::bt(&TrainConfig::default()).pooled_l2(&[1e-2, 1e-1]);
    /// assert_eq!(m.search_cfg(m.cfg()).ensemble, 4);
    /// let m = m.searched_with(1);
    /// assert_eq!((m.search_cfg(m.cfg()).ensemble, m.cfg().ensemble), (1, 4));
    /// ```
    pub fn search_cfg(&self, cfg: &TrainConfig) -> TrainConfig {
        search_cfg(cfg, self.search_members())
    }

    /// The same method with `members` ensemble members in each validation
    /// training of its search ([`Method::search_members`]); the name is
    /// unchanged, and a method without a search is returned as it is.
    pub fn searched_with(mut self, members: usize) -> Self {
        if let Some(e) = &mut self.eps_search {
            e.members = Some(members);
        } else if let Some(s) = &mut self.recipe.search {
            s.members = Some(members);
        }
        self
    }

    /// R4 with the PAV L2 soft rank (the paper's recipe).
    pub fn r4_pav(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-pav",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                ..base.clone()
            },
        )
    }

    /// R4 with the paper's offline network (`models/mini.py` of IRLL/R4: one
    /// hidden layer of 5 ReLU units).
    pub fn r4_mini(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-mini",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                hidden: vec![5],
                ..base.clone()
            },
        )
    }

    /// R4 with the Sinkhorn soft rank, ε = [`SINKHORN_EPS`].
    pub fn r4_sinkhorn(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-sinkhorn",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::Sinkhorn,
                eps: SINKHORN_EPS,
                ..base.clone()
            },
        )
    }

    /// R4 with the OT soft rank as the R4 authors wrote it
    /// (`lossFunctions/rMSE_ot.py`: z-scored returns, no squash), at strength
    /// `eps` (theirs is [`SINKHORN_ZSCORE_EPS`](crate::train::SINKHORN_ZSCORE_EPS)).
    pub fn r4_ot(base: &TrainConfig, eps: f64) -> Self {
        Self::untuned(
            "r4-ot",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::SinkhornZscore,
                eps,
                ..base.clone()
            },
        )
    }

    /// R4 (PAV, the paper's settings) plus a logistic term on the misordered
    /// cross-class pairs of each group ([`Loss::RmseLogistic`]).
    pub fn r4_logistic(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-logistic",
            TrainConfig {
                loss: Loss::RmseLogistic,
                soft_rank: SoftRankKind::PavL2,
                ..base.clone()
            },
        )
    }

    /// R4 (PAV, the paper's settings) plus Bradley–Terry over every
    /// cross-class pair of each group ([`Loss::RmseBt`]).
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// use r4_train::train::{Loss, TrainConfig};
    /// let m = Method::r4_bt(&TrainConfig::paper());
    /// assert_eq!((m.name.as_str(), m.cfg().loss), ("r4-bt", Loss::RmseBt));
    /// ```
    pub fn r4_bt(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-bt",
            TrainConfig {
                loss: Loss::RmseBt,
                soft_rank: SoftRankKind::PavL2,
                ..base.clone()
            },
        )
    }

    /// R4 (PAV) on bigger groups whose within-class targets follow the
    /// current predicted order ([`WithinClass::Predicted`]): 4 trajectories
    /// per class and a quarter of `base`'s groups, so a step sees as many
    /// trajectories as `base`'s.
    pub fn r4_predicted(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-predicted",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                per_class: 4 * base.per_class.max(1),
                batch: (base.batch / 4).max(1),
                within_class: WithinClass::Predicted,
                ..base.clone()
            },
        )
    }

    /// R4 (PAV) trained twice as long with the learning rate decayed to 0 on
    /// a half cosine, keeping the checkpoint with the best pairwise accuracy
    /// on a class-stratified 20% of the training set (evaluated every 100
    /// steps).
    pub fn r4_decay(base: &TrainConfig) -> Self {
        Self::untuned(
            "r4-decay",
            TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                steps: 2 * base.steps,
                lr_decay: true,
                val_frac: VALIDATION_FRAC,
                eval_every: 100,
                ..base.clone()
            },
        )
    }

    /// R4 (PAV) with ε relative to the step's detached return spread
    /// ([`Loss::RmseScaled`]) at strength `eps`.
    pub fn r4_scaled(base: &TrainConfig, eps: f64) -> Self {
        Self::untuned(
            "r4-scaled",
            TrainConfig {
                loss: Loss::RmseScaled,
                soft_rank: SoftRankKind::PavL2,
                eps,
                ..base.clone()
            },
        )
    }

    /// White et al.'s own RbRL recipe ([`TrainConfig::rbrl`]: their loss,
    /// 3 × 256 leaky-ReLU units, a tanh output, 3 members), with `base`'s
    /// steps, batch, learning rate, seed and data settings.
    ///
    /// ```
    /// use r4_train::experiment::Method;
    /// let m = Method::rbrl_net(&r4_train::train::TrainConfig::paper());
    /// assert_eq!((m.name.as_str(), m.cfg().ensemble), ("rbrl-net", 3));
    /// ```
    pub fn rbrl_net(base: &TrainConfig) -> Self {
        let own = TrainConfig::rbrl();
        Self::untuned(
            "rbrl-net",
            TrainConfig {
                loss: own.loss,
                hidden: own.hidden,
                activation: own.activation,
                output_activation: own.output_activation,
                ensemble: own.ensemble,
                ..base.clone()
            },
        )
    }

    /// The RbRL baseline.
    pub fn rbrl(base: &TrainConfig) -> Self {
        Self::untuned(
            "rbrl",
            TrainConfig {
                loss: Loss::Rbrl,
                ..base.clone()
            },
        )
    }

    /// The RbRL variant with boundaries fixed at the class shares.
    pub fn rbrl_fixed(base: &TrainConfig) -> Self {
        Self::untuned(
            "rbrl-fixed",
            TrainConfig {
                loss: Loss::RbrlFixed,
                ..base.clone()
            },
        )
    }

    /// The Bradley–Terry baseline.
    pub fn bt(base: &TrainConfig) -> Self {
        Self::untuned(
            "bt",
            TrainConfig {
                loss: Loss::BradleyTerry,
                ..base.clone()
            },
        )
    }
}

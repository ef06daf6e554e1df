//! Keyword options → `TrainConfig` / `OnlineConfig`, with the `r4 train`
//! defaults (the Sinkhorn ε default included). Keywords are the library's
//! field names (`val_frac`, `per_class`, ...), plus `linear=True` for
//! `hidden=[]`.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use r4_infer::{Named, OutputActivation};
use r4_train::fit::{Recipe, SearchOptions};
use r4_train::online::OnlineConfig;
use r4_train::train::{TrainConfig, default_eps};

use crate::errors::{Kind, err};

/// Every training keyword.
pub const TRAIN_KEYS: &[&str] = &[
    "loss",
    "pair_weight",
    "steps",
    "batch",
    "lr",
    "lr_decay",
    "hidden",
    "linear",
    "activation",
    "output_activation",
    "l2",
    "soft_rank",
    "eps",
    "zscore",
    "per_class",
    "within_class",
    "gamma",
    "state_only",
    "normalize",
    "ensemble",
    "bootstrap",
    "seed",
    "threads",
    "val_frac",
    "eval_every",
    "patience",
];

/// The online learner's own keywords.
pub const ONLINE_KEYS: &[&str] = &[
    "segment_len",
    "recent",
    "low_fraction",
    "low_share",
    "best_window",
    "strategy",
];

fn bad(key: &str, want: &str, v: &Bound<'_, PyAny>) -> PyErr {
    let shown = v.repr().map(|r| r.to_string()).unwrap_or_default();
    err(Kind::Config, format!("`{key}` is {shown}; expected {want}"))
}

fn get<'py, T: FromPyObjectOwned<'py>>(
    key: &str,
    want: &str,
    v: &Bound<'py, PyAny>,
) -> PyResult<T> {
    // Booleans are integers to Python; refuse them where a number is meant.
    if want != "True or False" && v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad(key, want, v));
    }
    v.extract::<T>().map_err(|_| bad(key, want, v))
}

/// `v` as one of a named setting's values: a string the library's
/// `FromStr` takes (its names, or an alias), with `_` read as `-`; refused
/// with the names listed.
fn named<T: Named + std::str::FromStr>(key: &str, v: &Bound<'_, PyAny>) -> PyResult<T> {
    let quoted: Vec<String> = T::NAMES.iter().map(|n| format!("\"{n}\"")).collect();
    let want = match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    };
    let s: String = get(key, &want, v)?;
    s.replace('_', "-").parse().map_err(|_| bad(key, &want, v))
}

/// `v` as an output activation's name.
fn output_named(key: &str, v: &Bound<'_, PyAny>) -> PyResult<OutputActivation> {
    named(key, v)
}

fn unknown(key: &str, allowed: &[&[&str]]) -> PyErr {
    let all: Vec<&str> = allowed.iter().flat_map(|k| k.iter().copied()).collect();
    PyTypeError::new_err(format!(
        "unknown option `{key}`; the options are: {}",
        all.join(", ")
    ))
}

/// Applies one training keyword; false if `key` is not one.
fn apply_train(
    cfg: &mut TrainConfig,
    eps_given: &mut bool,
    key: &str,
    v: &Bound<'_, PyAny>,
) -> PyResult<bool> {
    match key {
        "loss" => cfg.loss = named(key, v)?,
        "pair_weight" => cfg.pair_weight = get::<f64>(key, "a number at least 0", v)?,
        "steps" => cfg.steps = get(key, "a positive integer", v)?,
        "batch" => cfg.batch = get(key, "a positive integer", v)?,
        "lr" => cfg.lr = get::<f64>(key, "a positive number", v)? as f32,
        "lr_decay" => cfg.lr_decay = get(key, "True or False", v)?,
        "hidden" => {
            if v.is_instance_of::<pyo3::types::PyString>() {
                return Err(bad(key, "a list of widths", v));
            }
            cfg.hidden = get(key, "a list of widths", v)?
        }
        "linear" => {
            if get::<bool>(key, "True or False", v)? {
                cfg.hidden = Vec::new();
            }
        }
        "activation" => cfg.activation = named(key, v)?,
        "output_activation" => cfg.output_activation = output_named(key, v)?,
        "l2" => cfg.l2 = get::<f64>(key, "a number", v)?,
        "soft_rank" => cfg.soft_rank = named(key, v)?,
        "eps" => {
            if !v.is_none() {
                cfg.eps = get(key, "a positive number", v)?;
                *eps_given = true;
            }
        }
        "zscore" => cfg.zscore = get(key, "True or False", v)?,
        "per_class" => cfg.per_class = get(key, "a positive integer", v)?,
        "within_class" => cfg.within_class = named(key, v)?,
        "gamma" => cfg.gamma = get(key, "a number in (0, 1]", v)?,
        "state_only" => cfg.state_only = get(key, "True or False", v)?,
        "normalize" => cfg.normalize = get(key, "True or False", v)?,
        "ensemble" => cfg.ensemble = get(key, "a positive integer", v)?,
        "bootstrap" => cfg.bootstrap = get(key, "True or False", v)?,
        "seed" => cfg.seed = get(key, "a non-negative integer", v)?,
        "threads" => cfg.threads = get(key, "a non-negative integer", v)?,
        "val_frac" => cfg.val_frac = get(key, "a number in [0, 1)", v)?,
        "eval_every" => cfg.eval_every = get(key, "a positive integer", v)?,
        "patience" => {
            cfg.patience = if v.is_none() {
                None
            } else {
                Some(get(key, "a positive integer or None", v)?)
            }
        }
        _ => return Ok(false),
    }
    Ok(true)
}

fn finish_eps(cfg: &mut TrainConfig, eps_given: bool) {
    if !eps_given {
        cfg.eps = default_eps(cfg.soft_rank);
    }
}

/// `r4.train`'s keywords as a [`Recipe`]: the training keywords, and the λ
/// and output options every front end shares ([`SearchOptions`]), checked
/// by the library's one [`Recipe::validate`].
pub fn train_config(options: Option<&Bound<'_, PyDict>>) -> PyResult<Recipe> {
    let mut cfg = Recipe::default().train;
    let mut eps_given = false;
    let mut o = SearchOptions::default();
    if let Some(opts) = options {
        for (k, v) in opts.iter() {
            let key: String = k.extract()?;
            match key.as_str() {
                "l2_choose" => {
                    let want = "a list of finite penalties >= 0";
                    if v.is_instance_of::<pyo3::types::PyString>() {
                        return Err(bad(&key, want, &v));
                    }
                    o.l2_choose = Some(get(&key, want, &v)?);
                }
                "l2_splits" => o.l2_splits = Some(get(&key, "a positive integer", &v)?),
                "l2_budget" => o.l2_budget = Some(get(&key, "a share of the steps in (0, 1]", &v)?),
                "l2_keep" => o.l2_keep = Some(get(&key, "an integer >= 0", &v)?),
                "l2_margin" => {
                    o.l2_margin = Some(get(&key, "a number of standard errors >= 0", &v)?)
                }
                "l2_members" => {
                    o.l2_members = Some(get(
                        &key,
                        "an integer from 1 to the most ensemble members",
                        &v,
                    )?)
                }
                "output_choose" => {
                    let want = "a list of output activations (\"linear\", \"tanh\", \"softplus\")";
                    if v.is_instance_of::<pyo3::types::PyString>() {
                        return Err(bad(&key, want, &v));
                    }
                    let items: Vec<Bound<'_, PyAny>> = get(&key, want, &v)?;
                    let list = items
                        .iter()
                        .map(|item| output_named(&key, item).map_err(|_| bad(&key, want, &v)))
                        .collect::<PyResult<Vec<_>>>()?;
                    o.output_choose = Some(list);
                }
                _ => {
                    if !apply_train(&mut cfg, &mut eps_given, &key, &v)? {
                        return Err(unknown(
                            &key,
                            &[
                                TRAIN_KEYS,
                                &[
                                    "l2_choose",
                                    "l2_splits",
                                    "l2_members",
                                    "l2_budget",
                                    "l2_margin",
                                    "l2_keep",
                                    "output_choose",
                                ],
                            ],
                        ));
                    }
                    match key.as_str() {
                        "l2" => o.l2 = Some(get::<f64>(&key, "a number", &v)?),
                        "output_activation" => o.output_activation = Some(cfg.output_activation),
                        _ => {}
                    }
                }
            }
        }
    }
    finish_eps(&mut cfg, eps_given);
    let recipe = Recipe::from_options(cfg, &o).map_err(|e| err(Kind::Config, e))?;
    recipe.validate().map_err(|e| err(Kind::Config, e))?;
    Ok(recipe)
}

/// `r4.OnlineLearner`'s keywords (the training ones and the online ones;
/// training defaults are the paper's single-member recipe).
pub fn online_config(options: Option<&Bound<'_, PyDict>>) -> PyResult<OnlineConfig> {
    let mut cfg = OnlineConfig::default();
    let mut eps_given = false;
    if let Some(o) = options {
        for (k, v) in o.iter() {
            let key: String = k.extract()?;
            if apply_train(&mut cfg.train, &mut eps_given, &key, &v)? {
                continue;
            }
            match key.as_str() {
                "segment_len" => cfg.segment_len = get(&key, "a positive integer", &v)?,
                "recent" => cfg.recent = get(&key, "a positive integer", &v)?,
                "low_fraction" => cfg.low_fraction = get(&key, "a number in (0, 1]", &v)?,
                "low_share" => cfg.low_share = get(&key, "a number in [0, 1]", &v)?,
                "best_window" => cfg.best_window = get(&key, "a number in [0, 1]", &v)?,
                "strategy" => cfg.strategy = named(&key, &v)?,
                _ => return Err(unknown(&key, &[TRAIN_KEYS, ONLINE_KEYS])),
            }
        }
    }
    finish_eps(&mut cfg.train, eps_given);
    cfg.validate().map_err(|e| err(Kind::Config, e))?;
    Ok(cfg)
}

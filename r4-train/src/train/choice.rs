//! What a search reports: each validation score as it lands ([`Scored`],
//! [`score_line`]), and its outcome ([`Choice`]), including the choices of a
//! search that scored nothing (data too small, one candidate).

use r4_infer::OutputActivation;

use super::TrainConfig;
use super::error::SearchError;
use super::search::Search;
use super::validation::{Knob, choice_json};

/// One validation score of a search, as [`Search::run`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    /// The validation split (0-based).
    pub split: usize,
    /// The candidate output activation (`None` when the search does not
    /// choose one).
    pub output: Option<OutputActivation>,
    /// The candidate λ.
    pub l2: f64,
    /// Its pairwise accuracy on the split's validation part.
    pub accuracy: f64,
    /// The validation steps it had trained when scored (fewer than the
    /// search's validation steps at the first rung of a halving search).
    pub steps: usize,
}

/// The line front ends show as a validation training of a search is scored
/// (`each` of [`Search::run`]) when the search has `splits` splits: the split
/// (left out when there is one), the candidate output when the search
/// chooses one, λ, the accuracy and the steps it was scored after.
///
/// ```
/// use r4_infer::OutputActivation;
/// use r4_train::train::{Scored, score_line};
/// let s = Scored { split: 1, output: None, l2: 0.1, accuracy: 0.99504, steps: 750 };
/// assert_eq!(score_line(&s, 5), "split 2/5, λ = 0.1: validation pairwise accuracy 0.9950 after 750 steps");
/// let s = Scored { split: 0, output: Some(OutputActivation::Softplus), l2: 0.01, accuracy: 1.0, steps: 375 };
/// assert_eq!(score_line(&s, 1), "softplus output, λ = 0.01: validation pairwise accuracy 1.0000 after 375 steps");
/// ```
pub fn score_line(s: &Scored, splits: usize) -> String {
    let which = if splits == 1 {
        String::new()
    } else {
        format!("split {}/{splits}, ", s.split + 1)
    };
    let output = match s.output {
        Some(o) => format!("{} output, ", o.name()),
        None => String::new(),
    };
    format!(
        "{which}{output}λ = {}: validation pairwise accuracy {:.4} after {} steps",
        s.l2, s.accuracy, s.steps
    )
}

/// The outcome of an [`Search`]: the λ (and output activation) to train
/// with and its record for the training report.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The λ chosen, or the fallback.
    pub l2: f64,
    /// The output activation chosen (the first of the search's `outputs`
    /// when it fell back); `None` when the search does not choose one.
    pub output: Option<OutputActivation>,
    /// Its mean validation accuracy (`None` when the search fell back).
    pub accuracy: Option<f64>,
    /// [`choice_json`]'s record; when the search fell back, `chosen` is the
    /// fallback, the accuracies are empty and `skipped` says why. A search
    /// over outputs adds `outputs` (their names), `chosen_output` and
    /// `validation_accuracy_by_output` (each output's accuracies over
    /// `grid`), and `validation_accuracy` is the chosen output's.
    pub report: serde_json::Value,
    /// Why nothing was scored, when it fell back (the data were too small
    /// for a validation split) or had one candidate alone.
    pub skipped: Option<String>,
}

impl Choice {
    /// `cfg` with the chosen λ and, when the search chose one, output
    /// activation: what trains on all of the data.
    ///
    /// ```
    /// use r4_infer::OutputActivation;
    /// use r4_train::train::Choice;
    /// use r4_train::train::TrainConfig;
    /// let c = Choice { l2: 0.1, output: Some(OutputActivation::Softplus), accuracy: None, report: serde_json::Value::Null, skipped: None };
    /// let cfg = c.apply(&TrainConfig::recommended());
    /// assert_eq!((cfg.l2, cfg.output_activation), (0.1, OutputActivation::Softplus));
    /// ```
    pub fn apply(&self, cfg: &TrainConfig) -> TrainConfig {
        with_output(&Knob::L2.set(cfg, self.l2), self.output)
    }
}

/// The report's `outputs` (the search's candidates) and `chosen_output`.
pub(crate) fn output_json(
    report: &mut serde_json::Value,
    search: &Search,
    chosen: OutputActivation,
) {
    report["outputs"] =
        serde_json::json!(search.outputs.iter().map(|o| o.name()).collect::<Vec<_>>());
    report["chosen_output"] = serde_json::json!(chosen.name());
}

/// The output activations a search over `outputs` scores, in order: each of
/// them, or `None` alone (the training's own output) when `outputs` is empty.
pub(crate) fn output_candidates(outputs: &[OutputActivation]) -> Vec<Option<OutputActivation>> {
    if outputs.is_empty() {
        vec![None]
    } else {
        outputs.iter().copied().map(Some).collect()
    }
}

/// `cfg` with the candidate output activation `output` (unchanged for
/// `None`).
pub(crate) fn with_output(cfg: &TrainConfig, output: Option<OutputActivation>) -> TrainConfig {
    let mut c = cfg.clone();
    if let Some(o) = output {
        c.output_activation = o;
    }
    c
}

/// The choice when the data are too small for a validation split: the
/// search's fallback λ (and first output), or the refusal `e` without one.
pub(crate) fn fall_back(
    search: &Search,
    members: usize,
    output: Option<OutputActivation>,
    e: SearchError,
) -> Result<Choice, SearchError> {
    let Some(l2) = search.fallback else {
        return Err(e);
    };
    Ok(skipped(search, members, output, l2, e.to_string()))
}

/// Why a search with one candidate trains it without scoring it.
pub(crate) struct SingleCandidate {
    pub l2: f64,
}

impl std::fmt::Display for SingleCandidate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "one candidate (λ = {}): nothing to choose, so no validation training",
            self.l2
        )
    }
}

/// The choice of a search that did not score: `l2` (and `output`), with
/// `why` in the report's `skipped`.
pub(crate) fn skipped(
    search: &Search,
    members: usize,
    output: Option<OutputActivation>,
    l2: f64,
    why: String,
) -> Choice {
    let mut report = choice_json(&[], search.splits, members);
    report["grid"] = serde_json::json!(search.grid);
    report["chosen"] = serde_json::json!(l2);
    report["skipped"] = serde_json::json!(why);
    if let Some(o) = output {
        output_json(&mut report, search, o);
    }
    Choice {
        l2,
        output,
        accuracy: None,
        report,
        skipped: Some(why),
    }
}

//! The whole certificate of a dataset, as the `r4 certify` command and the
//! Python package report it: the LP, the soft certificate when infeasible,
//! and the membership of a linear model.

use r4_infer::Model;

use super::{
    Certificate, CertifyConfig, CertifyError, FeatureConfig, Features, Membership, SoftConfig,
    SoftResult, certify, linear_model_weights, membership, soft,
};
use crate::data::Dataset;

/// What to certify and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportOptions {
    /// The features φ.
    pub features: FeatureConfig,
    /// Margins below this fraction of max |Φ − mean Φ| count as zero.
    pub tolerance: f64,
    /// Run the soft certificate when the ratings are infeasible.
    pub soft: bool,
    /// Fixed margin of the soft certificate.
    pub soft_margin: f64,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            features: FeatureConfig {
                state_only: false,
                constant: false,
                gamma: 1.0,
            },
            tolerance: CertifyConfig::default().tolerance,
            soft: true,
            soft_margin: SoftConfig::default().margin,
        }
    }
}

/// The certificate of one dataset (and optionally one model).
#[derive(Debug, Clone)]
pub struct Report {
    /// The features built from the data.
    pub features: Features,
    /// The options used.
    pub options: ReportOptions,
    /// The LP certificate.
    pub cert: Certificate,
    /// The soft certificate (only when infeasible and asked for); its own
    /// failure does not fail the report.
    pub soft: Option<Result<SoftResult, CertifyError>>,
    /// The model's weights over the features and their membership.
    pub membership: Option<(Vec<f64>, Membership)>,
}

/// Certifies `data` and, with `model`, checks that linear model against it.
///
/// ```
/// use r4_train::certify::{ReportOptions, report};
/// let (data, _) = r4_train::sim::arm::generate(30, 3, 0);
/// let r = report(&data, &ReportOptions::default(), None)?;
/// assert_eq!(r.json()["trajectories"], 30);
/// # Ok::<(), r4_train::certify::CertifyError>(())
/// ```
pub fn report(
    data: &Dataset,
    opts: &ReportOptions,
    model: Option<&Model<'_>>,
) -> Result<Report, CertifyError> {
    let features = Features::from_dataset(data, opts.features)?;
    let cfg = CertifyConfig {
        tolerance: opts.tolerance,
        ..CertifyConfig::default()
    };
    let cert = certify(&features, &cfg)?;
    let soft_result = (!cert.feasible && opts.soft).then(|| {
        let sc = SoftConfig {
            margin: opts.soft_margin,
            ..SoftConfig::default()
        };
        soft(&features, &cfg, &sc)
    });
    let member = match model {
        None => None,
        Some(m) => {
            let w = linear_model_weights(m, &features, data.obs_dim, data.act_dim)?;
            let mem = membership(&features, &w, Some(&cert))?;
            Some((w, mem))
        }
    };
    Ok(Report {
        features,
        options: *opts,
        cert,
        soft: soft_result,
        membership: member,
    })
}

impl Report {
    /// The report as JSON: the keys of `r4 certify --json` (`data` and
    /// `membership.model`, the file names, are null; front ends fill them).
    pub fn json(&self) -> serde_json::Value {
        let to_value = |v: serde_json::Result<serde_json::Value>| {
            v.unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() }))
        };
        let soft_json = match &self.soft {
            None => serde_json::Value::Null,
            Some(Ok(s)) => to_value(serde_json::to_value(s)),
            Some(Err(e)) => serde_json::json!({ "error": e.to_string() }),
        };
        let member_json = match &self.membership {
            None => serde_json::Value::Null,
            Some((w, m)) => {
                let mut v = to_value(serde_json::to_value(m));
                v["model"] = serde_json::Value::Null;
                v["w"] = serde_json::json!(w);
                v
            }
        };
        let (f, c, fc) = (&self.features, &self.cert, &self.options.features);
        serde_json::json!({
            "data": serde_json::Value::Null,
            "trajectories": f.n,
            "features": { "names": f.names, "state_only": fc.state_only, "constant": fc.constant, "gamma": fc.gamma },
            "feasible": c.feasible,
            "margin": c.margin,
            "smallest_gap": c.smallest_gap,
            "margin_bound": c.margin_bound,
            "w": c.w,
            "thresholds": c.thresholds,
            "classes": c.classes,
            "conflicts": c.conflicts,
            "solver": c.stats,
            "soft": soft_json,
            "membership": member_json,
        })
    }
}

//! Is a learned linear reward inside the feasible set?

use r4_infer::Model;
use serde::Serialize;

use super::features::Features;
use super::lp::{boundary_extremes, dot, score_order};
use super::{Certificate, CertifyError};

/// How a linear `w` orders the rated trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Membership {
    /// Pairs `(i, j)` with `class_i < class_j` but `w·Φ_i ≥ w·Φ_j`.
    pub violating_pairs: u64,
    /// Pairs from different classes.
    pub total_pairs: u64,
    /// Smallest gap `min_{c>k} w·Φ − max_{c≤k} w·Φ` over boundaries.
    pub smallest_gap: f64,
    /// Half the smallest gap over `‖w‖_∞`: the margin `w / ‖w‖_∞` achieves
    /// in the certificate's units (negative when it misorders).
    pub normalized_margin: f64,
    /// `normalized_margin` over the certified optimum (when feasible).
    pub ratio_to_optimum: Option<f64>,
    /// No violating pair and a positive gap.
    pub inside: bool,
}

/// Checks `w` (one weight per feature of `f`) against the ratings.
///
/// ```
/// use r4_train::certify::{certify, membership, CertifyConfig, Features};
/// let f = Features::from_rows(vec![0.0, 1.0, 2.0, 3.0], 1, vec![0, 0, 1, 1]).unwrap();
/// let c = certify(&f, &CertifyConfig::default()).unwrap();
/// let m = membership(&f, &[2.0], Some(&c)).unwrap();
/// assert!(m.inside && m.violating_pairs == 0);
/// assert!((m.ratio_to_optimum.unwrap() - 1.0).abs() < 1e-6);
/// let m = membership(&f, &[-1.0], Some(&c)).unwrap();
/// assert_eq!((m.violating_pairs, m.total_pairs), (4, 4));
/// ```
pub fn membership(
    f: &Features,
    w: &[f64],
    cert: Option<&Certificate>,
) -> Result<Membership, CertifyError> {
    if w.len() != f.d {
        return Err(CertifyError::Shape(format!(
            "{} weights for {} features",
            w.len(),
            f.d
        )));
    }
    if w.iter().any(|v| !v.is_finite()) {
        return Err(CertifyError::Model("the weights are not finite".into()));
    }
    let k = f.classes.iter().copied().max().unwrap_or(0) as usize + 1;
    let scores: Vec<f64> = f.phi.chunks_exact(f.d).map(|r| dot(r, w)).collect();
    if scores.iter().any(|s| !s.is_finite()) {
        return Err(CertifyError::Overflow);
    }
    // In score order (ties: higher class first) a violating pair is an
    // earlier element of a higher class.
    let cls: Vec<usize> = f.classes.iter().map(|&c| c as usize).collect();
    let mut seen = vec![0u64; k];
    let mut violating = 0u64;
    for i in score_order(&scores, &cls) {
        violating += seen[cls[i] + 1..].iter().sum::<u64>();
        seen[cls[i]] += 1;
    }
    let mut total = 0u64;
    let mut below = 0u64;
    for &n in &seen {
        total += n * below;
        below += n;
    }
    let present: Vec<usize> = (0..k).filter(|&c| seen[c] > 0).collect();
    // Boundaries next to empty classes repeat a present boundary's gap or
    // are unbounded, so the minimum is over present boundaries.
    let smallest = boundary_extremes(&scores, |i| cls[i], k)
        .iter()
        .map(|(lo, hi)| hi - lo)
        .fold(f64::INFINITY, f64::min);
    if present.len() < 2 {
        return Err(CertifyError::OneClass {
            class: present[0] as u32,
            trajectories: f.n,
        });
    }
    let norm = w.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let normalized_margin = if norm > 0.0 {
        smallest / 2.0 / norm
    } else {
        0.0
    };
    let ratio_to_optimum = cert
        .filter(|c| c.feasible && c.margin > 0.0)
        .map(|c| normalized_margin / c.margin);
    Ok(Membership {
        violating_pairs: violating,
        total_pairs: total,
        smallest_gap: smallest,
        normalized_margin,
        ratio_to_optimum,
        inside: violating == 0 && smallest > 0.0 && norm > 0.0,
    })
}

/// The weights of a linear model file (no hidden layer) on the features of
/// `f`: the ensemble mean of `output_scale · W_j · inv_std_j`, and, when the
/// features have a constant, the bias folded with the normalisation and the
/// output shift.
///
/// Errors when the model has hidden layers or a nonlinear output, its input
/// sizes differ from the
/// data's, the features drop actions the model uses, or the model's bias
/// would make returns depend on trajectory length while the features have no
/// constant.
pub fn linear_model_weights(
    model: &Model<'_>,
    f: &Features,
    obs_dim: usize,
    act_dim: usize,
) -> Result<Vec<f64>, CertifyError> {
    let cfg = f
        .config
        .ok_or_else(|| CertifyError::Model("the features were not built from a dataset".into()))?;
    let spec = model.spec();
    if spec.depth != 0 {
        return Err(CertifyError::Model(format!(
            "the model has {} hidden layer(s); the certificate reasons about linear rewards (train with --linear)",
            spec.depth
        )));
    }
    if spec.output_activation != r4_infer::OutputActivation::Linear {
        return Err(CertifyError::Model(format!(
            "the model's output passes through {}; the certificate reasons about linear rewards (train without --output-activation)",
            spec.output_activation.name()
        )));
    }
    if model.obs_dim() != obs_dim {
        return Err(CertifyError::Model(format!(
            "the model takes {} observation values, the data has {obs_dim}",
            model.obs_dim()
        )));
    }
    let m_act = model.act_dim();
    if m_act != 0 && m_act != act_dim {
        return Err(CertifyError::Model(format!(
            "the model takes {m_act} action values, the data has {act_dim}"
        )));
    }
    let (mean, inv_std) = model.normalization();
    let inputs = mean.len();
    let members = model.members();
    let scale = f64::from(spec.output_scale);
    let mut wx = vec![0.0f64; inputs];
    let mut c = 0.0f64;
    for k in 0..members {
        let p = model
            .member_params(k)
            .map_err(|e| CertifyError::Model(e.to_string()))?;
        let mut ck = f64::from(p[inputs]);
        for j in 0..inputs {
            let wj = f64::from(p[j]) * f64::from(inv_std[j]);
            wx[j] += scale * wj / members as f64;
            ck -= wj * f64::from(mean[j]);
        }
        c += scale * ck / members as f64;
    }
    c += f64::from(spec.output_shift);
    let act_feats = if cfg.state_only { 0 } else { act_dim };
    let mut w = Vec::with_capacity(f.d);
    w.extend_from_slice(&wx[..obs_dim]);
    if act_feats > 0 {
        if m_act > 0 {
            w.extend_from_slice(&wx[obs_dim..]);
        } else {
            w.extend(std::iter::repeat_n(0.0, act_feats));
        }
    } else if m_act > 0 && wx[obs_dim..].iter().any(|&v| v != 0.0) {
        return Err(CertifyError::Model(
            "the model uses actions but the features are state-only (drop --state-only)".into(),
        ));
    }
    if cfg.constant {
        w.push(c);
    } else if c != 0.0 {
        let (lo, hi) = f
            .discount_sums
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &g| {
                (a.min(g), b.max(g))
            });
        if hi - lo > 1e-12 * hi.abs().max(1.0) {
            return Err(CertifyError::Model(
                "the model's bias makes its returns depend on trajectory length, which these features cannot express (add --constant)".into(),
            ));
        }
    }
    debug_assert_eq!(w.len(), f.d);
    Ok(w)
}

//! Trajectory features `Φ(T) = Σ_t γ^t φ(s_t, a_t)` in `f64`.

use crate::data::Dataset;

use super::CertifyError;

/// Which per-step features `φ(s, a)` the certificate reasons about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureConfig {
    /// `φ = s` instead of `φ = [s, a]`.
    pub state_only: bool,
    /// Append a constant 1 to `φ` (its return is `Σ γ^t`, which matters when
    /// trajectory lengths differ).
    pub constant: bool,
    /// Discount `γ` in `(0, 1]`.
    pub gamma: f64,
}

impl Default for FeatureConfig {
    /// `φ = [s, a]`, no constant, `γ = 1`.
    fn default() -> Self {
        Self {
            state_only: false,
            constant: false,
            gamma: 1.0,
        }
    }
}

/// One row `Φ(T_i)` per trajectory, with its rating class.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// Number of trajectories.
    pub n: usize,
    /// Features per trajectory.
    pub d: usize,
    /// `n × d`, row-major.
    pub phi: Vec<f64>,
    /// Rating class of each row.
    pub classes: Vec<u32>,
    /// `Σ_t γ^t` of each trajectory (its "length" under discounting).
    pub discount_sums: Vec<f64>,
    /// A name per feature (`s0`, `a1`, `const`, ...).
    pub names: Vec<String>,
    /// How the rows were built (`None` for rows given directly).
    pub config: Option<FeatureConfig>,
}

impl Features {
    /// `Φ` of every trajectory of `data`.
    ///
    /// ```
    /// use r4_train::certify::{FeatureConfig, Features};
    /// use r4_train::data::Dataset;
    ///
    /// // Two trajectories of one step each, obs size 1, act size 1.
    /// let data = Dataset::from_trajectories(
    ///     std::path::Path::new("inline"), 1, 1,
    ///     vec![(vec![1.0], vec![0.5], 0, None), (vec![2.0], vec![0.5], 1, None)],
    /// ).unwrap();
    /// let f = Features::from_dataset(&data, FeatureConfig::default()).unwrap();
    /// assert_eq!((f.n, f.d), (2, 2));
    /// assert_eq!(f.row(1), &[2.0, 0.5]);
    /// ```
    pub fn from_dataset(data: &Dataset, cfg: FeatureConfig) -> Result<Self, CertifyError> {
        if !(cfg.gamma > 0.0 && cfg.gamma <= 1.0) {
            return Err(CertifyError::Gamma(cfg.gamma));
        }
        let act_dim = if cfg.state_only { 0 } else { data.act_dim };
        let d = data.obs_dim + act_dim + usize::from(cfg.constant);
        let mut names: Vec<String> = (0..data.obs_dim).map(|j| format!("s{j}")).collect();
        names.extend((0..act_dim).map(|j| format!("a{j}")));
        if cfg.constant {
            names.push("const".into());
        }
        let n = data.len();
        let mut phi = vec![0.0f64; n * d];
        let mut discount_sums = vec![0.0f64; n];
        for i in 0..n {
            let row = &mut phi[i * d..(i + 1) * d];
            let mut g = 1.0f64;
            let mut gsum = 0.0f64;
            for t in data.offsets[i]..data.offsets[i + 1] {
                let s = &data.obs[t * data.obs_dim..(t + 1) * data.obs_dim];
                for (r, &v) in row.iter_mut().zip(s) {
                    *r += g * f64::from(v);
                }
                if act_dim > 0 {
                    let a = &data.act[t * act_dim..(t + 1) * act_dim];
                    for (r, &v) in row[data.obs_dim..].iter_mut().zip(a) {
                        *r += g * f64::from(v);
                    }
                }
                gsum += g;
                g *= cfg.gamma;
            }
            if cfg.constant {
                row[d - 1] = gsum;
            }
            discount_sums[i] = gsum;
        }
        let f = Self {
            n,
            d,
            phi,
            classes: data.ratings.clone(),
            discount_sums,
            names,
            config: Some(cfg),
        };
        f.check()?;
        Ok(f)
    }

    /// Rows given directly (`phi` is `classes.len() × d`, row-major); every
    /// discount sum is taken as 1.
    ///
    /// ```
    /// use r4_train::certify::Features;
    /// let f = Features::from_rows(vec![0.0, 1.0, 2.0], 1, vec![0, 1, 2]).unwrap();
    /// assert_eq!(f.row(2), &[2.0]);
    /// assert!(Features::from_rows(vec![0.0, f64::NAN], 1, vec![0, 1]).is_err());
    /// ```
    pub fn from_rows(phi: Vec<f64>, d: usize, classes: Vec<u32>) -> Result<Self, CertifyError> {
        if phi.len() != classes.len() * d {
            return Err(CertifyError::Shape(format!(
                "{} feature values for {} trajectories of {d} features",
                phi.len(),
                classes.len()
            )));
        }
        let n = classes.len();
        let f = Self {
            n,
            d,
            phi,
            classes,
            discount_sums: vec![1.0; n],
            names: (0..d).map(|j| format!("x{j}")).collect(),
            config: None,
        };
        f.check()?;
        Ok(f)
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.phi[i * self.d..(i + 1) * self.d]
    }

    /// The rows whose indices are in `idx`, in that order.
    pub fn subset(&self, idx: &[usize]) -> Self {
        let mut phi = Vec::with_capacity(idx.len() * self.d);
        for &i in idx {
            phi.extend_from_slice(self.row(i));
        }
        Self {
            n: idx.len(),
            d: self.d,
            phi,
            classes: idx.iter().map(|&i| self.classes[i]).collect(),
            discount_sums: idx.iter().map(|&i| self.discount_sums[i]).collect(),
            names: self.names.clone(),
            config: self.config,
        }
    }

    fn check(&self) -> Result<(), CertifyError> {
        if self.n == 0 {
            return Err(CertifyError::Empty);
        }
        if self.d == 0 {
            return Err(CertifyError::NoFeatures);
        }
        if let Some(k) = self.phi.iter().position(|v| !v.is_finite()) {
            return Err(CertifyError::NonFinite {
                trajectory: k / self.d,
                feature: k % self.d,
            });
        }
        Ok(())
    }
}

//! A built-in planar two-link reaching arm, like MuJoCo's Reacher, and
//! scripted controllers of varied quality: rated rollouts with nothing but
//! this crate.
//!
//! * Dynamics: two rigid links (lengths 0.1 and 0.11, masses 0.04, 0.036 at
//!   the link centres) with the full Lagrangian mass matrix and Coriolis
//!   terms, MuJoCo Reacher's joint armature 1, damping 1 and motor gear 200
//!   (torques `200 · a`, `a ∈ [-1, 1]²`); semi-implicit
//!   Euler, two 0.01 s substeps per control step, 50 steps.
//! * Observation (10): `cos θ1, cos θ2, sin θ1, sin θ2, target x, target y,
//!   θ̇1, θ̇2, fingertip − target (x, y)` — Reacher-v5's layout.
//! * Reward: `−‖fingertip − target‖ − ‖a‖²` (distance plus control cost).
//! * Controllers: Jacobian-transpose PD towards the target with a random gain,
//!   damping and Gaussian action noise per rollout, some purely random; so
//!   returns spread from poor to good.
//! * Ratings: returns cut into `classes` equally filled classes by quantiles.

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::data::Dataset;

/// Observation size.
pub const OBS_DIM: usize = 10;
/// Action size.
pub const ACT_DIM: usize = 2;
/// Control steps per episode.
pub const HORIZON: usize = 50;

const L1: f64 = 0.1;
const L2: f64 = 0.11;
const M1: f64 = 0.04;
const M2: f64 = 0.036;
const GEAR: f64 = 200.0;
const DAMPING: f64 = 1.0;
const ARMATURE: f64 = 1.0;
const DT: f64 = 0.01;
const SUBSTEPS: usize = 2;

/// State of the arm and its target.
#[derive(Debug, Clone, Copy)]
pub struct Arm {
    /// Joint angles.
    pub q: [f64; 2],
    /// Joint velocities.
    pub qd: [f64; 2],
    /// Target position.
    pub target: [f64; 2],
}

impl Arm {
    /// A random start: joints uniform in ±0.1 rad, target uniform in the disc of radius 0.2.
    pub fn reset(rng: &mut impl Rng) -> Self {
        let target = loop {
            let t = [rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)];
            if t[0] * t[0] + t[1] * t[1] < 0.04 {
                break t;
            }
        };
        Self {
            q: [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
            qd: [
                rng.random_range(-0.005..0.005),
                rng.random_range(-0.005..0.005),
            ],
            target,
        }
    }

    /// Fingertip position.
    pub fn fingertip(&self) -> [f64; 2] {
        let (a, b) = (self.q[0], self.q[0] + self.q[1]);
        [L1 * a.cos() + L2 * b.cos(), L1 * a.sin() + L2 * b.sin()]
    }

    /// The 10-dimensional observation.
    pub fn observe(&self) -> [f32; OBS_DIM] {
        let tip = self.fingertip();
        [
            self.q[0].cos() as f32,
            self.q[1].cos() as f32,
            self.q[0].sin() as f32,
            self.q[1].sin() as f32,
            self.target[0] as f32,
            self.target[1] as f32,
            self.qd[0] as f32,
            self.qd[1] as f32,
            (tip[0] - self.target[0]) as f32,
            (tip[1] - self.target[1]) as f32,
        ]
    }

    /// Applies action `a` (clipped to [-1, 1]) for one control step and
    /// returns the reward of that step.
    pub fn step(&mut self, a: [f64; 2]) -> f64 {
        let a = [a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)];
        let tip = self.fingertip();
        let dist = ((tip[0] - self.target[0]).powi(2) + (tip[1] - self.target[1]).powi(2)).sqrt();
        let reward = -dist - (a[0] * a[0] + a[1] * a[1]);
        let (lc1, lc2) = (L1 / 2.0, L2 / 2.0);
        let (i1, i2) = (M1 * L1 * L1 / 12.0, M2 * L2 * L2 / 12.0);
        for _ in 0..SUBSTEPS {
            let c2 = self.q[1].cos();
            let s2 = self.q[1].sin();
            let m11 = ARMATURE
                + i1
                + i2
                + M1 * lc1 * lc1
                + M2 * (L1 * L1 + lc2 * lc2 + 2.0 * L1 * lc2 * c2);
            let m12 = i2 + M2 * (lc2 * lc2 + L1 * lc2 * c2);
            let m22 = ARMATURE + i2 + M2 * lc2 * lc2;
            let h = M2 * L1 * lc2 * s2;
            let (w1, w2) = (self.qd[0], self.qd[1]);
            let c = [-h * w2 * (2.0 * w1 + w2), h * w1 * w1];
            let tau = [
                GEAR * a[0] - DAMPING * w1 - c[0],
                GEAR * a[1] - DAMPING * w2 - c[1],
            ];
            let det = m11 * m22 - m12 * m12;
            let acc = [
                (m22 * tau[0] - m12 * tau[1]) / det,
                (m11 * tau[1] - m12 * tau[0]) / det,
            ];
            for ((q, qd), a) in self.q.iter_mut().zip(self.qd.iter_mut()).zip(acc) {
                *qd = (*qd + DT * a).clamp(-50.0, 50.0);
                *q += DT * *qd;
            }
        }
        reward
    }
}

/// A scripted controller's settings.
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    /// Task-space gain of the Jacobian-transpose PD law.
    pub gain: f64,
    /// Joint damping gain.
    pub damping: f64,
    /// Std of Gaussian action noise.
    pub noise: f64,
}

impl Controller {
    /// A random controller: about one in six is pure noise, the rest PD laws
    /// of random quality.
    pub fn random(rng: &mut impl Rng) -> Self {
        if rng.random_range(0.0..1.0) < 0.15 {
            return Self {
                gain: 0.0,
                damping: 0.0,
                noise: rng.random_range(0.2..1.0),
            };
        }
        Self {
            gain: 10f64.powf(rng.random_range(0.3..2.2)),
            damping: rng.random_range(0.0..0.3),
            noise: rng.random_range(0.0..0.6),
        }
    }

    /// The action at `arm`.
    pub fn act(&self, arm: &Arm, rng: &mut impl Rng) -> [f64; 2] {
        let tip = arm.fingertip();
        let e = [arm.target[0] - tip[0], arm.target[1] - tip[1]];
        let (a, b) = (arm.q[0], arm.q[0] + arm.q[1]);
        // Jacobian of the fingertip w.r.t. the joints.
        let j = [
            [-L1 * a.sin() - L2 * b.sin(), -L2 * b.sin()],
            [L1 * a.cos() + L2 * b.cos(), L2 * b.cos()],
        ];
        let mut u = [0.0; 2];
        for (k, uk) in u.iter_mut().enumerate() {
            *uk = self.gain * (j[0][k] * e[0] + j[1][k] * e[1]) - self.damping * arm.qd[k];
            *uk += self.noise * rng.sample::<f64, _>(StandardNormal);
        }
        u
    }
}

/// `n` rated rollouts of the arm (seeded), rated into `classes` equally
/// filled classes by return quantiles. Also returns the class thresholds.
pub fn generate(n: usize, classes: usize, seed: u64) -> (Dataset, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut obs = Vec::with_capacity(n.saturating_mul(HORIZON * OBS_DIM).min(1 << 24));
    let mut act = Vec::with_capacity(n.saturating_mul(HORIZON * ACT_DIM).min(1 << 24));
    let mut returns = Vec::with_capacity(n.min(1 << 20));
    for _ in 0..n {
        let mut arm = Arm::reset(&mut rng);
        let ctl = Controller::random(&mut rng);
        let mut g = 0.0;
        for _ in 0..HORIZON {
            obs.extend_from_slice(&arm.observe());
            let a = ctl.act(&arm, &mut rng);
            let a = [a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)];
            act.extend_from_slice(&[a[0] as f32, a[1] as f32]);
            g += arm.step(a);
        }
        returns.push(g);
    }
    let mut sorted = returns.clone();
    sorted.sort_by(f64::total_cmp);
    let classes = classes.clamp(2, n.max(2));
    let thresholds: Vec<f64> = (1..classes)
        .map(|k| sorted[(k * n / classes).min(n - 1)])
        .collect();
    let ratings: Vec<u32> = returns
        .iter()
        .map(|r| thresholds.iter().filter(|&&t| *r >= t).count() as u32)
        .collect();
    let ds = Dataset {
        obs_dim: OBS_DIM,
        act_dim: ACT_DIM,
        obs,
        act,
        offsets: (0..=n).map(|i| i * HORIZON).collect(),
        num_classes: ratings.iter().max().map_or(0, |&m| m as usize + 1),
        ratings,
        true_return: Some(returns),
        horizon: HORIZON,
        layout: None,
    };
    (ds, thresholds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rollouts_are_seeded_rated_and_varied() {
        let (a, th) = generate(40, 4, 3);
        let (b, _) = generate(40, 4, 3);
        assert_eq!(a, b);
        assert_eq!(th.len(), 3);
        assert_eq!(a.class_counts(), vec![10, 10, 10, 10]);
        let r = a.true_return.as_ref().unwrap();
        let (lo, hi) = r
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(hi - lo > 5.0, "returns should spread: {lo}..{hi}");
        assert!(a.obs.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn pd_control_reaches_the_target() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut arm = Arm::reset(&mut rng);
        arm.target = [0.1, 0.1];
        let ctl = Controller {
            gain: 60.0,
            damping: 0.05,
            noise: 0.0,
        };
        for _ in 0..200 {
            let a = ctl.act(&arm, &mut rng);
            arm.step(a);
        }
        let tip = arm.fingertip();
        let d = ((tip[0] - 0.1).powi(2) + (tip[1] - 0.1).powi(2)).sqrt();
        assert!(d < 0.03, "distance {d}");
    }
}

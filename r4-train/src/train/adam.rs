//! Adam (Kingma & Ba), with PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8,
//! L2 penalty added to the gradient (PyTorch `weight_decay`).

/// Adam state for a flat parameter vector.
#[derive(Debug, Clone)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator constant.
    pub eps: f32,
    /// L2 penalty λ: the loss gains `λ‖θ‖²`, the gradient `2λθ`.
    pub l2: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

impl Adam {
    /// Fresh state for `n` parameters; λ is narrowed here, once, to the f32
    /// the weights are updated in.
    pub fn new(n: usize, lr: f32, l2: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            l2: l2 as f32,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One update of `params` along `grad` (which it may modify).
    pub fn step(&mut self, params: &mut [f32], grad: &mut [f32]) {
        self.t += 1;
        let bc1 = 1.0 - self.beta1.powi(self.t);
        let bc2 = 1.0 - self.beta2.powi(self.t);
        let step = self.lr / bc1;
        let inv_bc2_sqrt = 1.0 / bc2.sqrt();
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grad.iter_mut())
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            if self.l2 != 0.0 {
                *g += 2.0 * self.l2 * *p;
            }
            *m = self.beta1 * *m + (1.0 - self.beta1) * *g;
            *v = self.beta2 * *v + (1.0 - self.beta2) * *g * *g;
            *p -= step * *m / ((*v).sqrt() * inv_bc2_sqrt + self.eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_a_quadratic() {
        let mut p = vec![3.0f32, -2.0];
        let mut opt = Adam::new(2, 0.1, 0.0);
        for _ in 0..500 {
            let mut g = vec![2.0 * (p[0] - 1.0), 2.0 * (p[1] + 0.5)];
            opt.step(&mut p, &mut g);
        }
        assert!(
            (p[0] - 1.0).abs() < 1e-2 && (p[1] + 0.5).abs() < 1e-2,
            "{p:?}"
        );
    }
}

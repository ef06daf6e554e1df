//! Minimality/completeness end to end: on realizable linear data the
//! certificate is feasible and the trainer's linear model lands inside the
//! feasible set (the paper's guarantee, checked through the model file).
#![cfg(feature = "certify")]

use r4_infer::OwnedModel;
use r4_train::certify::{
    CertifyConfig, CertifyError, FeatureConfig, Features, certify, linear_model_weights, membership,
};
use r4_train::data::Dataset;
use r4_train::train::{TrainConfig, train};

/// `n` trajectories of `len` steps, obs 3 and act 1, rated into 3 classes by
/// a linear return, keeping the trajectories farthest from the thresholds.
fn linear_data(n: usize, len: usize, seed: u64) -> Dataset {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 40) as f32 / (1u32 << 24) as f32) * 2.0 - 1.0
    };
    let w = [0.8f32, -0.5, 0.3, 0.6];
    let m = 2 * n;
    let mut trajs = Vec::with_capacity(m);
    for _ in 0..m {
        let obs: Vec<f32> = (0..len * 3).map(|_| next()).collect();
        let act: Vec<f32> = (0..len).map(|_| next()).collect();
        let ret: f64 = (0..len)
            .map(|t| {
                let s = &obs[t * 3..t * 3 + 3];
                f64::from(w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * act[t])
            })
            .sum();
        trajs.push((obs, act, ret));
    }
    let mut rets: Vec<f64> = trajs.iter().map(|t| t.2).collect();
    rets.sort_by(f64::total_cmp);
    let cuts = [rets[m / 3], rets[2 * m / 3]];
    let near = |r: f64| {
        cuts.iter()
            .map(|c| (r - c).abs())
            .fold(f64::INFINITY, f64::min)
    };
    trajs.sort_by(|a, b| near(b.2).total_cmp(&near(a.2)));
    trajs.truncate(n);
    let raw = trajs
        .into_iter()
        .map(|(o, a, r)| {
            let c = cuts.iter().filter(|&&c| r >= c).count() as i64;
            (o, a, c, Some(r))
        })
        .collect();
    Dataset::from_trajectories(std::path::Path::new("synthetic"), 3, 1, raw).unwrap()
}

#[test]
#[ignore = "statistical: run in release (scripts/test.sh)"]
fn trained_linear_model_is_inside_the_certified_set() {
    let data = linear_data(300, 10, 21);
    let f = Features::from_dataset(&data, FeatureConfig::default()).unwrap();
    let cert = certify(&f, &CertifyConfig::default()).unwrap();
    assert!(cert.feasible && cert.margin > 0.0);
    let cfg = TrainConfig {
        hidden: vec![],
        ensemble: 1,
        steps: 2000,
        lr: 3e-3,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &data, None, &|_, _, _| {}).unwrap();
    let bytes = r4_infer::encode(&t.parts()).unwrap();
    let model = OwnedModel::from_bytes(&bytes).unwrap();
    let w = linear_model_weights(&model.model(), &f, data.obs_dim, data.act_dim).unwrap();
    let m = membership(&f, &w, Some(&cert)).unwrap();
    assert!(m.inside, "{m:?}");
    assert_eq!(m.violating_pairs, 0);
    let ratio = m.ratio_to_optimum.unwrap();
    assert!(ratio > 0.0 && ratio <= 1.0 + 1e-6, "ratio {ratio}");
    // The effective weights reproduce the model's own returns.
    let mut storage = vec![0.0f32; model.floats().len()];
    let loaded = r4_infer::decode(&bytes)
        .unwrap()
        .load_into(&mut storage)
        .unwrap();
    let i = 7;
    let mut r = 0.0f64;
    for step in data.offsets[i]..data.offsets[i + 1] {
        let obs = &data.obs[step * 3..step * 3 + 3];
        let act = &data.act[step..step + 1];
        r += f64::from(loaded.reward(obs, act).unwrap());
    }
    let lin: f64 = f.row(i).iter().zip(&w).map(|(a, b)| a * b).sum();
    // The bias is dropped (equal lengths): compare differences of two returns.
    let j = 8;
    let mut rj = 0.0f64;
    for step in data.offsets[j]..data.offsets[j + 1] {
        rj += f64::from(
            loaded
                .reward(&data.obs[step * 3..step * 3 + 3], &data.act[step..step + 1])
                .unwrap(),
        );
    }
    let linj: f64 = f.row(j).iter().zip(&w).map(|(a, b)| a * b).sum();
    assert!(((r - rj) - (lin - linj)).abs() < 1e-3 * (1.0 + (r - rj).abs()));
}

#[test]
fn model_weights_need_a_linear_model_and_matching_features() {
    let data = linear_data(60, 4, 3);
    let f = Features::from_dataset(&data, FeatureConfig::default()).unwrap();
    // A tiny MLP is refused.
    let cfg = TrainConfig {
        hidden: vec![4],
        ensemble: 1,
        steps: 2,
        batch: 8,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &data, None, &|_, _, _| {}).unwrap();
    let model = OwnedModel::from_bytes(&r4_infer::encode(&t.parts()).unwrap()).unwrap();
    assert!(matches!(
        linear_model_weights(&model.model(), &f, 3, 1),
        Err(CertifyError::Model(_))
    ));
    // A linear one: weights for every feature; wrong data sizes refused.
    let cfg = TrainConfig {
        hidden: vec![],
        ..cfg
    };
    let t = train(&cfg, &data, None, &|_, _, _| {}).unwrap();
    let model = OwnedModel::from_bytes(&r4_infer::encode(&t.parts()).unwrap()).unwrap();
    assert_eq!(
        linear_model_weights(&model.model(), &f, 3, 1)
            .unwrap()
            .len(),
        4
    );
    assert!(linear_model_weights(&model.model(), &f, 2, 1).is_err());
    // State-only features cannot express a model that uses actions.
    let g = Features::from_dataset(
        &data,
        FeatureConfig {
            state_only: true,
            ..FeatureConfig::default()
        },
    )
    .unwrap();
    assert!(matches!(
        linear_model_weights(&model.model(), &g, 3, 1),
        Err(CertifyError::Model(_))
    ));
    // With a constant the bias has a column.
    let h = Features::from_dataset(
        &data,
        FeatureConfig {
            constant: true,
            ..FeatureConfig::default()
        },
    )
    .unwrap();
    assert_eq!(
        linear_model_weights(&model.model(), &h, 3, 1)
            .unwrap()
            .len(),
        5
    );
}

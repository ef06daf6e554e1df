//! The trainer's batched network and the exported file compute the same
//! rewards (to float rounding), member by member.

use r4_train::sim::arm;
use r4_train::train::{TrainConfig, inputs, train};

#[test]
fn exported_members_match_the_trainer() {
    let (ds, _) = arm::generate(40, 4, 1);
    let cfg = TrainConfig {
        steps: 20,
        batch: 8,
        hidden: vec![16, 16],
        ensemble: 3,
        threads: 2,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &ds, None, &|_, _, _| {}).unwrap();
    let bytes = r4_infer::encode(&t.parts()).unwrap();
    let owned = r4_infer::OwnedModel::from_bytes(&bytes).unwrap();
    let model = owned.model();
    let shape = t.shape();
    let p = shape.param_count();
    let x = inputs(&ds, false, &t.input_mean, &t.input_inv_std);
    let mut y = vec![0.0f32; ds.total_steps()];
    for k in 0..3 {
        r4_train::train::net::predict(
            &shape,
            &t.params[k * p..(k + 1) * p],
            &x,
            ds.total_steps(),
            &mut y,
        );
        for (s, &ys) in y.iter().enumerate() {
            let r = model
                .member_reward(
                    k,
                    &ds.obs[s * 10..(s + 1) * 10],
                    &ds.act[s * 2..(s + 1) * 2],
                )
                .unwrap();
            let b = ys * t.spec.output_scale;
            assert!(
                (r - b).abs() <= 1e-5 * (1.0 + r.abs()),
                "member {k} step {s}: file {r}, trainer {b}"
            );
        }
    }
}

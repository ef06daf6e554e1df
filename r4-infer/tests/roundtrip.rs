//! Encode → decode gives bit-identical outputs, through every loading path.

mod common;

use common::{Rng, aligned, random_model};
use r4_core::{Mlp, param_count};
use r4_infer::{InferError, decode, encode};

type Small = Mlp<12, 16, 2, { param_count(12, 16, 2) }>;

#[test]
fn fixed_runtime_and_borrowed_paths_agree_bit_for_bit() {
    for (seed, hidden) in [
        (1u64, vec![16u32, 16]),
        (2, vec![]),
        (3, vec![7]),
        (4, vec![5, 9, 3, 2]),
    ] {
        let m = random_model(seed, 10, 2, true, &hidden, 3);
        let bytes = encode(&m.parts()).unwrap();
        let r = decode(&bytes).unwrap();
        assert_eq!(r.spec(), &m.spec);
        assert_eq!(r.encoded_len(), bytes.len());
        let mut storage = vec![0.0; r.float_count()];
        let copied = r.load_into(&mut storage).unwrap();
        let buf = aligned(&bytes);
        let abytes: &[u8] = &bytemuck::cast_slice(&buf)[..bytes.len()];
        let borrowed = decode(abytes).unwrap().borrow().unwrap();
        let mut hv = heapless::Vec::<f32, 4096>::new();
        let hl = r.load_into_heapless(&mut hv).unwrap();
        let mut rng = Rng(seed * 31);
        for _ in 0..100 {
            let obs: Vec<f32> = (0..10).map(|_| rng.f32() * 3.0).collect();
            let act: Vec<f32> = (0..2).map(|_| rng.f32()).collect();
            let x: Vec<f32> = obs.iter().chain(&act).copied().collect();
            // Reference: r4-core directly over the original floats.
            let p = m.spec.params_per_member().unwrap();
            let mut sum = 0.0f32;
            let mut ys = Vec::new();
            for k in 0..3 {
                let view = r4_core::mlp::MlpView::new(
                    m.spec.shape().unwrap(),
                    &m.params[k * p..(k + 1) * p],
                    &m.mean,
                    &m.inv_std,
                    m.spec.output_scale,
                )
                .unwrap();
                let y = view.forward(&x).unwrap();
                assert_eq!(
                    copied.member_reward(k, &obs, &act).unwrap().to_bits(),
                    y.to_bits()
                );
                sum += y;
                ys.push(y);
            }
            let want = sum / 3.0;
            // The population std of the members' rewards, in member order.
            let var = ys.iter().map(|v| (v - want) * (v - want)).sum::<f32>() / 3.0;
            let want_std = var.sqrt();
            assert!(want_std > 0.0, "members that differ");
            for model in [&copied, &borrowed, &hl] {
                assert_eq!(model.reward(&obs, &act).unwrap().to_bits(), want.to_bits());
                let (mean, std) = model.reward_ensemble(&obs, &act).unwrap();
                assert_eq!(mean.to_bits(), want.to_bits());
                assert_eq!(std.to_bits(), want_std.to_bits(), "{std} vs {want_std}");
            }
        }
    }
}

#[test]
fn batch_rewards_equal_row_rewards_bit_for_bit() {
    for (seed, hidden, members) in [
        (21u64, vec![100u32, 100], 1u32),
        (22, vec![300, 7], 3),
        (23, vec![], 2),
        (24, vec![600], 1),
    ] {
        let m = random_model(seed, 10, 2, true, &hidden, members);
        let owned = r4_infer::OwnedModel::from_bytes(&encode(&m.parts()).unwrap()).unwrap();
        let model = owned.model();
        let mut rng = Rng(seed);
        let rows = 37;
        let obs: Vec<f32> = (0..rows * 10).map(|_| rng.f32() * 3.0).collect();
        let act: Vec<f32> = (0..rows * 2).map(|_| rng.f32()).collect();
        let mut out = vec![0.0f32; rows];
        model.reward_batch(&obs, &act, &mut out).unwrap();
        for r in 0..rows {
            let one = model
                .reward(&obs[r * 10..(r + 1) * 10], &act[r * 2..(r + 1) * 2])
                .unwrap();
            assert_eq!(one.to_bits(), out[r].to_bits(), "hidden {hidden:?} row {r}");
        }
        let mut bad = obs.clone();
        bad[15] = f32::NAN;
        out.fill(7.0);
        assert!(model.reward_batch(&bad, &act, &mut out).is_err());
        assert!(out.iter().all(|&v| v == 7.0), "out untouched on bad input");
        assert!(model.reward_batch(&obs[1..], &act, &mut out).is_err());
    }
}

#[test]
fn fixed_size_model_matches_file() {
    let m = random_model(9, 10, 2, true, &[16, 16], 1);
    let bytes = encode(&m.parts()).unwrap();
    let r = decode(&bytes).unwrap();
    let fixed: Small = r.to_fixed(0).unwrap();
    assert_eq!(&fixed.params[..], &m.params[..]);
    let mut storage = vec![0.0; r.float_count()];
    let model = r.load_into(&mut storage).unwrap();
    let mut rng = Rng(5);
    for _ in 0..100 {
        let x: [f32; 12] = core::array::from_fn(|_| rng.f32() * 2.0);
        assert_eq!(
            fixed.forward(&x).to_bits(),
            model.reward(&x[..10], &x[10..]).unwrap().to_bits()
        );
    }
    match r.to_fixed::<12, 16, 1, { param_count(12, 16, 1) }>(0) {
        Err(InferError::ShapeMismatch { expected, found }) => {
            assert_eq!(expected.to_string(), "12-16-1");
            assert_eq!(found.to_string(), "12-16-16-1");
        }
        other => panic!("expected a shape mismatch, got {other:?}"),
    }
    assert!(matches!(
        r.to_fixed::<12, 16, 2, { param_count(12, 16, 2) }>(1),
        Err(InferError::NoSuchMember { .. })
    ));
}

#[test]
fn state_only_models_take_no_action() {
    let m = random_model(11, 4, 3, false, &[8], 1);
    let bytes = encode(&m.parts()).unwrap();
    let mut storage = vec![0.0; 256];
    let model = decode(&bytes).unwrap().load_into(&mut storage).unwrap();
    assert_eq!(model.act_dim(), 0);
    assert!(model.reward(&[0.1, 0.2, 0.3, 0.4], &[]).is_ok());
    assert!(matches!(
        model.reward(&[0.1, 0.2, 0.3, 0.4], &[1.0, 2.0, 3.0]),
        Err(InferError::InputLength { what: "action", .. })
    ));
}

#[test]
fn returns_sum_discounted_rewards() {
    let m = random_model(12, 3, 1, true, &[6], 2);
    let bytes = encode(&m.parts()).unwrap();
    let mut storage = vec![0.0; 256];
    let model = decode(&bytes).unwrap().load_into(&mut storage).unwrap();
    let mut rng = Rng(1);
    let obs: Vec<f32> = (0..15).map(|_| rng.f32()).collect();
    let act: Vec<f32> = (0..5).map(|_| rng.f32()).collect();
    let g = model.trajectory_return(&obs, &act, 5).unwrap();
    let mut want = 0.0f64;
    for t in 0..5 {
        want += 0.99f64.powi(t as i32)
            * model
                .reward(&obs[3 * t..3 * t + 3], &act[t..t + 1])
                .unwrap() as f64;
    }
    assert!((g - want).abs() < 1e-9, "{g} vs {want}");
    assert!(model.trajectory_return(&obs, &act, 4).is_err());
}

#[test]
fn bad_inputs_and_storage_are_errors() {
    let m = random_model(13, 3, 1, true, &[6], 1);
    let bytes = encode(&m.parts()).unwrap();
    let r = decode(&bytes).unwrap();
    let mut small = vec![0.0; r.float_count() - 1];
    assert!(matches!(
        r.load_into(&mut small),
        Err(InferError::CapacityTooSmall { .. })
    ));
    let mut hv = heapless::Vec::<f32, 8>::new();
    assert!(matches!(
        r.load_into_heapless(&mut hv),
        Err(InferError::CapacityTooSmall { .. })
    ));
    let mut storage = vec![0.0; r.float_count()];
    let model = r.load_into(&mut storage).unwrap();
    assert_eq!(
        model.reward(&[0.0, f32::NAN, 0.0], &[0.0]),
        Err(InferError::NonFiniteInput {
            what: "observation",
            index: 1
        })
    );
    assert!(model.reward(&[0.0, 0.0, 0.0], &[f32::INFINITY]).is_err());
    assert!(model.reward(&[0.0; 2], &[0.0]).is_err());
    // Misaligned buffers cannot be borrowed in place, but still decode.
    let buf = aligned(&[&[0u8][..], &bytes].concat());
    let shifted = &bytemuck::cast_slice::<u32, u8>(&buf)[1..bytes.len() + 1];
    assert_eq!(
        decode(shifted).unwrap().borrow().unwrap_err(),
        InferError::Misaligned
    );
    // Encoding refuses inconsistent parts.
    let mut bad = random_model(14, 3, 1, true, &[6], 1);
    bad.params[3] = f32::NAN;
    assert!(
        matches!(encode(&bad.parts()), Err(InferError::NonFiniteWeight { index }) if index == 2 * 4 + 3)
    );
    bad.params.pop();
    assert!(matches!(
        encode(&bad.parts()),
        Err(InferError::InputLength { .. })
    ));
}

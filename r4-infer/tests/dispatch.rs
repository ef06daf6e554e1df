//! Every build of the reward kernels (baseline, AVX2, AVX-512 where the CPU
//! has them) gives the bits of r4-core's single-row reference walk
//! (`MlpView::forward`), for every block remainder (1..=9 rows, blocks of 4)
//! and for layer widths that are not multiples of any vector length, wide
//! enough to take the 2-row and 1-row block paths and every step of the
//! block ladder (blocks of the build's width, 64, 32, 8, and the last
//! outputs alone or riding with the last block), with ReLU and a linear
//! output and with leaky ReLU and a tanh output.
#![cfg(feature = "std")]

use r4_infer::dispatch::{ALL, Isa, reward, reward_batch};
use r4_infer::{Activation, ModelParts, ModelSpec, OutputActivation, OwnedModel, encode};

fn lcg(s: &mut u32) -> f32 {
    *s = s.wrapping_mul(1664525).wrapping_add(1013904223);
    (*s >> 8) as f32 / (1u32 << 24) as f32 - 0.5
}

fn model(obs: u32, act: u32, hidden: &[u32], members: u32, seed: u32) -> Vec<u8> {
    model_with(obs, act, hidden, members, seed, false)
}

fn model_with(obs: u32, act: u32, hidden: &[u32], members: u32, seed: u32, rbrl: bool) -> Vec<u8> {
    let mut spec = ModelSpec::new(obs, act, act > 0, hidden).unwrap();
    if rbrl {
        spec.activation = Activation::LeakyRelu;
        spec.output_activation = OutputActivation::Tanh;
    }
    spec.members = members;
    spec.output_scale = 1.7;
    spec.output_shift = 0.25;
    let d = spec.input_dim();
    let p = spec.params_per_member().unwrap() * members as usize;
    let mut s = seed;
    let params: Vec<f32> = (0..p).map(|_| lcg(&mut s) * 0.6).collect();
    let mean: Vec<f32> = (0..d).map(|_| lcg(&mut s)).collect();
    let inv: Vec<f32> = (0..d).map(|_| 1.0 + lcg(&mut s)).collect();
    encode(&ModelParts {
        spec,
        input_mean: &mean,
        input_inv_std: &inv,
        params: &params,
    })
    .unwrap()
}

/// The reference: each member's `MlpView::forward` on the concatenated
/// input, summed in member order, as `Model::reward` documents.
fn reference(m: &r4_infer::Model<'_>, obs: &[f32], act: &[f32]) -> f32 {
    let x: Vec<f32> = obs.iter().chain(act).copied().collect();
    let k = m.members();
    let mut sum = 0.0f32;
    for i in 0..k {
        sum += m.member(i).unwrap().forward(&x).unwrap();
    }
    (if k == 1 { sum } else { sum / k as f32 }) + m.spec().output_shift
}

#[test]
fn every_build_every_remainder_every_width_is_bit_identical() {
    let shapes: &[(u32, u32, &[u32], u32)] = &[
        (12, 2, &[100, 100], 1),
        (10, 2, &[7], 3),
        (5, 0, &[13, 9, 31], 2),
        (3, 1, &[], 2),
        (17, 4, &[257], 1),
        (9, 3, &[600, 33], 1),
        (6, 1, &[67, 72], 1),
    ];
    let builds: Vec<Isa> = ALL.into_iter().filter(|i| i.available()).collect();
    eprintln!("builds on this CPU: {builds:?}");
    // A build the CPU has but `available` skips would go untested: compare
    // with the CPU's own feature list, read independently of the library.
    let cpu = cpu_builds();
    assert!(
        cpu.iter().all(|i| builds.contains(i)),
        "the CPU has {cpu:?} but only {builds:?} are exercised"
    );
    let cases = shapes.iter().flat_map(|s| [(s, false), (s, true)]);
    for (si, (&(od, ad, hidden, members), rbrl)) in cases.enumerate() {
        let bytes = model_with(od, ad, hidden, members, 11 + si as u32, rbrl);
        let owned = OwnedModel::from_bytes(&bytes).unwrap();
        let m = owned.model();
        let (od, ad) = (od as usize, m.act_dim());
        let mut s = 99u32 + si as u32;
        for rows in 1..=9usize {
            let obs: Vec<f32> = (0..rows * od).map(|_| 3.0 * lcg(&mut s)).collect();
            let act: Vec<f32> = (0..rows * ad).map(|_| 3.0 * lcg(&mut s)).collect();
            let want: Vec<u32> = (0..rows)
                .map(|r| {
                    reference(&m, &obs[r * od..(r + 1) * od], &act[r * ad..(r + 1) * ad]).to_bits()
                })
                .collect();
            for &isa in &builds {
                let mut out = vec![0.0f32; rows];
                reward_batch(isa, &m, &obs, &act, &mut out).unwrap();
                let got: Vec<u32> = out.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, want, "{isa:?} batch, shape {si}, {rows} rows");
                for r in 0..rows {
                    let one = reward(
                        isa,
                        &m,
                        &obs[r * od..(r + 1) * od],
                        &act[r * ad..(r + 1) * ad],
                    )
                    .unwrap();
                    assert_eq!(
                        one.to_bits(),
                        want[r],
                        "{isa:?} single, shape {si}, row {r}"
                    );
                }
            }
            // The public entry points (dispatched) agree too.
            let mut out = vec![0.0f32; rows];
            m.reward_batch(&obs, &act, &mut out).unwrap();
            assert_eq!(out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want);
        }
    }
}

/// The builds this CPU supports, from the kernel's flag list
/// (`/proc/cpuinfo`) where there is one, else from `std`'s detection.
fn cpu_builds() -> Vec<Isa> {
    let flags: Option<Vec<String>> = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("flags"))
            .map(|l| l.split_whitespace().map(str::to_string).collect())
    });
    let has = |f: &str| match &flags {
        Some(v) => v.iter().any(|x| x == f),
        #[cfg(target_arch = "x86_64")]
        None => match f {
            "avx2" => std::arch::is_x86_feature_detected!("avx2"),
            _ => std::arch::is_x86_feature_detected!("avx512f"),
        },
        #[cfg(not(target_arch = "x86_64"))]
        None => false,
    };
    let mut out = vec![Isa::Baseline];
    if cfg!(target_arch = "x86_64") {
        if has("avx2") {
            out.push(Isa::Avx2);
        }
        if has("avx512f") {
            out.push(Isa::Avx512);
        }
    }
    out
}

#[test]
fn a_build_the_cpu_lacks_falls_back_to_the_baseline() {
    let bytes = model(4, 1, &[8], 1, 3);
    let owned = OwnedModel::from_bytes(&bytes).unwrap();
    let m = owned.model();
    let (obs, act) = ([0.1f32, 0.2, 0.3, 0.4], [0.5f32]);
    let base = reward(Isa::Baseline, &m, &obs, &act).unwrap();
    for isa in ALL {
        assert_eq!(
            reward(isa, &m, &obs, &act).unwrap().to_bits(),
            base.to_bits()
        );
    }
    assert!(Isa::best().available());
}

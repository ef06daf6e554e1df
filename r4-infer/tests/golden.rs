//! The committed golden files pin the byte layout: encoding the same model must
//! give the same bytes, and decoding it must give the same rewards. A
//! deliberate format change regenerates them with `R4_BLESS=1 cargo test -p
//! r4-infer --test golden` and bumps `FORMAT_VERSION`. `golden.r4` is a
//! version 1 file (ReLU, linear output), which the encoder must keep writing
//! byte for byte; `golden_v2.r4` is a version 2 file (leaky ReLU, tanh);
//! `golden_v3.r4` a version 3 file (ReLU, softplus output); `golden_v4.r4`
//! the version 1 model with training notes (the loss, the reward's
//! statistics), a version 4 file.

mod common;

use r4_infer::{
    Activation, FORMAT_VERSION, InferError, OutputActivation, StepRewardStats, TrainNotes, decode,
    encode, r4_core,
};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/golden.r4");
const GOLDEN_V2: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/golden_v2.r4");
const GOLDEN_V3: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/golden_v3.r4");
const GOLDEN_V4: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/golden_v4.r4");

/// Rewards of the golden model at the inputs below, recorded when the file was
/// made (bit patterns of f32).
const INPUTS: [([f32; 2], [f32; 1]); 3] = [
    ([0.0, 0.0], [0.0]),
    ([0.5, -1.0], [2.0]),
    ([-3.0, 1.5], [0.25]),
];
const EXPECTED: [u32; 3] = [0xbe5a2de2, 0xbc906c30, 0xbd327cc4];

#[test]
fn golden_file_is_stable() {
    let model = common::golden_model();
    let bytes = encode(&model.parts()).unwrap();
    if std::env::var_os("R4_BLESS").is_some() {
        std::fs::write(GOLDEN, &bytes).unwrap();
        let mut storage = vec![0.0; 64];
        let m = decode(&bytes).unwrap().load_into(&mut storage).unwrap();
        for (o, a) in INPUTS {
            println!("{:#010x}", m.reward(&o, &a).unwrap().to_bits());
        }
        return;
    }
    let golden = std::fs::read(GOLDEN).expect("golden file");
    assert_eq!(&golden[4..6], &1u16.to_le_bytes());
    assert_eq!(
        bytes, golden,
        "the encoding changed: bump FORMAT_VERSION and re-bless"
    );
    let mut storage = vec![0.0; 64];
    let m = decode(&golden).unwrap().load_into(&mut storage).unwrap();
    assert_eq!(m.members(), 2);
    assert_eq!(m.spec().gamma, 0.99);
    for ((o, a), want) in INPUTS.iter().zip(EXPECTED) {
        let got = m.reward(o, a).unwrap();
        assert_eq!(got.to_bits(), want, "reward at {o:?} {a:?}: {got}");
        // The recorded bits are the definition's value, not only the
        // implementation's: the f64 reference agrees.
        let exact = reference(&model, &[o[0], o[1], a[0]]);
        assert!((got as f64 - exact).abs() < 1e-5, "{got} vs {exact}");
        // The fixed-size path agrees: mean of the two members.
        let r = decode(&golden).unwrap();
        let m0: Fixed = r.to_fixed(0).unwrap();
        let m1: Fixed = r.to_fixed(1).unwrap();
        let x = [o[0], o[1], a[0]];
        assert_eq!(((m0.forward(&x) + m1.forward(&x)) / 2.0).to_bits(), want);
    }
}

type Fixed = r4_core::Mlp<3, 4, 1, { r4_core::param_count(3, 4, 1) }>;

/// The version 2 golden model: the version 1 one with leaky-ReLU hidden
/// layers and a tanh output.
fn golden_v2_model() -> common::Owned {
    let mut m = common::golden_model();
    m.spec.activation = Activation::LeakyRelu;
    m.spec.output_activation = OutputActivation::Tanh;
    m
}

/// Rewards of the version 2 golden model at `INPUTS` (f32 bit patterns).
const EXPECTED_V2: [u32; 3] = [0xbe451c46, 0xbc804f10, 0xbcf74890];

/// The reward in f64, straight from the definition.
fn reference(m: &common::Owned, x: &[f32]) -> f64 {
    let slope = match m.spec.activation {
        Activation::LeakyRelu => 0.01,
        _ => 0.0,
    };
    let out = |y: f64| match m.spec.output_activation {
        OutputActivation::Tanh => y.tanh(),
        OutputActivation::Softplus => y.exp().ln_1p(),
        _ => y,
    };
    let h = m.spec.hidden[0] as usize;
    let d = x.len();
    let p = m.params.len() / m.spec.members as usize;
    let z: Vec<f64> = (0..d)
        .map(|j| (x[j] as f64 - m.mean[j] as f64) * m.inv_std[j] as f64)
        .collect();
    let mut sum = 0.0;
    for k in 0..m.spec.members as usize {
        let w = &m.params[k * p..(k + 1) * p];
        let mut y = w[d * h + h + h] as f64;
        for u in 0..h {
            let mut a = w[d * h + u] as f64;
            for (j, zj) in z.iter().enumerate() {
                a += zj * w[j * h + u] as f64;
            }
            let a = if a < 0.0 { slope * a } else { a };
            y += a * w[d * h + h + u] as f64;
        }
        sum += m.spec.output_scale as f64 * out(y);
    }
    sum / m.spec.members as f64 + m.spec.output_shift as f64
}

/// The bytes of `model` as format `version`, checked against the golden
/// file at `path`: the same bytes, the same version, and rewards at `INPUTS`
/// equal to `expected` bit for bit and to [`reference`] within 1e-5. `None`
/// under `R4_BLESS=1`, which rewrites the file and prints the rewards.
fn check_golden(
    model: &common::Owned,
    path: &str,
    version: u16,
    expected: [u32; 3],
) -> Option<Vec<u8>> {
    let bytes = encode(&model.parts()).unwrap();
    assert_eq!(&bytes[4..6], &version.to_le_bytes());
    if std::env::var_os("R4_BLESS").is_some() {
        std::fs::write(path, &bytes).unwrap();
        let mut storage = vec![0.0; 64];
        let m = decode(&bytes).unwrap().load_into(&mut storage).unwrap();
        for (o, a) in INPUTS {
            println!("{:#010x}", m.reward(&o, &a).unwrap().to_bits());
        }
        return None;
    }
    let golden = std::fs::read(path).expect("golden file");
    assert_eq!(
        bytes, golden,
        "the encoding changed: bump FORMAT_VERSION and re-bless"
    );
    let r = decode(&golden).unwrap();
    assert_eq!(r.format_version(), version);
    assert_eq!(r.spec().activation, model.spec.activation);
    assert_eq!(r.spec().output_activation, model.spec.output_activation);
    let mut storage = vec![0.0; 64];
    let m = r.load_into(&mut storage).unwrap();
    for ((o, a), want) in INPUTS.iter().zip(expected) {
        let got = m.reward(o, a).unwrap();
        assert_eq!(got.to_bits(), want, "reward at {o:?} {a:?}: {got}");
        let exact = reference(model, &[o[0], o[1], a[0]]);
        assert!((got as f64 - exact).abs() < 1e-5, "{got} vs {exact}");
    }
    Some(golden)
}

/// `bytes` with its version field set to `version` and the CRC made valid.
fn with_version(mut bytes: Vec<u8>, version: u16) -> Vec<u8> {
    bytes[4..6].copy_from_slice(&version.to_le_bytes());
    let body = bytes.len() - 4;
    let crc = r4_infer::format::CRC32.checksum(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn golden_v2_file_is_stable_and_computes_leaky_relu_and_tanh() {
    let model = golden_v2_model();
    assert_eq!(model.spec.activation, Activation::LeakyRelu);
    assert_eq!(model.spec.output_activation, OutputActivation::Tanh);
    let Some(golden) = check_golden(&model, GOLDEN_V2, 2, EXPECTED_V2) else {
        return;
    };
    // The fixed-size model's hidden layers are ReLU: it refuses this file.
    assert!(matches!(
        decode(&golden)
            .unwrap()
            .to_fixed::<3, 4, 1, { r4_core::param_count(3, 4, 1) }>(0),
        Err(InferError::ShapeMismatch { .. })
    ));
}

/// The version 3 golden model: the version 1 one with a softplus output.
fn golden_v3_model() -> common::Owned {
    let mut m = common::golden_model();
    m.spec.output_activation = OutputActivation::Softplus;
    m
}

/// Rewards of the version 3 golden model at `INPUTS` (f32 bit patterns).
const EXPECTED_V3: [u32; 3] = [0x3edb7b5c, 0x3f072352, 0x3f0924ca];

#[test]
fn golden_v3_file_is_stable_and_computes_a_softplus_output() {
    let Some(golden) = check_golden(&golden_v3_model(), GOLDEN_V3, 3, EXPECTED_V3) else {
        return;
    };
    // A positive output scale makes every reward positive.
    assert!(EXPECTED_V3.iter().all(|&b| f32::from_bits(b) > 0.0));
    // The fixed-size model (ReLU hidden layers) takes the softplus output
    // with it and computes each member's bits.
    let file = decode(&golden).unwrap();
    let mut storage = vec![0.0; 64];
    let m = file.load_into(&mut storage).unwrap();
    for k in 0..file.spec().members as usize {
        let net = file
            .to_fixed::<3, 4, 1, { r4_core::param_count(3, 4, 1) }>(k)
            .unwrap();
        assert_eq!(net.output_act, r4_core::mlp::OutputAct::Softplus);
        for (o, a) in INPUTS {
            let want = m.member_reward(k, &o, &a).unwrap();
            assert_eq!(net.forward(&[o[0], o[1], a[0]]).to_bits(), want.to_bits());
            assert!(want > 0.0);
        }
    }
    // Patched to say version 2, the file is refused: version 2 readers
    // have no softplus, and this reader does not take one from them.
    assert!(matches!(
        decode(&with_version(golden, 2)),
        Err(InferError::Malformed(_))
    ));
}

#[test]
fn a_version_1_file_with_a_version_2_activation_is_refused() {
    // Patch the version field of a v2 file to 1: the v1 layout does not
    // parse (the output activation byte is extra) or says leaky ReLU, which
    // version 1 cannot hold; either way a typed error, never a misread.
    let bytes = encode(&golden_v2_model().parts()).unwrap();
    assert!(matches!(
        decode(&with_version(bytes.clone(), 1)),
        Err(InferError::Malformed(_))
    ));
    // A version past this library's is not read.
    let next = FORMAT_VERSION + 1;
    assert!(matches!(
        decode(&with_version(bytes, next)),
        Err(InferError::UnsupportedVersion { found, .. }) if found == next
    ));
}

/// The version 4 golden model: the version 1 one with training notes.
fn golden_v4_model() -> common::Owned {
    let mut m = common::golden_model();
    m.spec.notes = TrainNotes::with_loss("rmse-bt").unwrap();
    m.spec.notes.reward = Some(StepRewardStats {
        mean: -0.125,
        std: 0.5,
        fraction_positive: 0.25,
        return_length_corr: Some(-0.75),
    });
    m
}

#[test]
fn golden_v4_file_is_stable_and_records_the_loss_and_reward_statistics() {
    assert_eq!(FORMAT_VERSION, 4);
    let model = golden_v4_model();
    // The notes change nothing the reward is computed from.
    let Some(golden) = check_golden(&model, GOLDEN_V4, FORMAT_VERSION, EXPECTED) else {
        return;
    };
    let r = decode(&golden).unwrap();
    assert_eq!(r.spec().notes, model.spec.notes);
    assert_eq!(r.spec().notes.loss(), Some("rmse-bt"));
    // Without notes the same model is the version 1 file, byte for byte.
    let mut plain = golden_v4_model();
    plain.spec.notes = TrainNotes::default();
    assert_eq!(
        encode(&plain.parts()).unwrap(),
        std::fs::read(GOLDEN).unwrap()
    );
    // Patched to say version 3, the notes are bytes left over: refused.
    assert!(matches!(
        decode(&with_version(golden.clone(), 3)),
        Err(InferError::Malformed(_))
    ));
    // A version 4 file whose notes are cut off, or whose name is not a
    // name, is refused with a typed error.
    let mut cut = golden.clone();
    let end = cut.len() - 4;
    cut.remove(end - 1);
    let len = u32::from_le_bytes(cut[6..10].try_into().unwrap()) - 1;
    cut[6..10].copy_from_slice(&len.to_le_bytes());
    assert!(matches!(
        decode(&with_version(cut, 4)),
        Err(InferError::Malformed(_))
    ));
    let mut bad = golden_v4_model();
    bad.spec.notes.loss[0] = b'X';
    assert!(matches!(
        encode(&bad.parts()),
        Err(InferError::InvalidSpec(_))
    ));
    let at = golden
        .windows(7)
        .position(|w| w == b"rmse-bt")
        .expect("the name is in the file");
    let mut renamed = golden.clone();
    renamed[at] = b'X';
    assert!(matches!(
        decode(&with_version(renamed, 4)),
        Err(InferError::InvalidSpec(_))
    ));
}

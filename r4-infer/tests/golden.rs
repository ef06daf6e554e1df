//! The committed golden file pins the byte layout: encoding the same model must
//! give the same bytes, and decoding it must give the same rewards. A
//! deliberate format change regenerates it with `R4_BLESS=1 cargo test -p
//! r4-infer --test golden` and bumps `FORMAT_VERSION`.

mod common;

use r4_infer::{FORMAT_VERSION, decode, encode, r4_core};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/golden.r4");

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
    assert_eq!(&golden[4..6], &FORMAT_VERSION.to_le_bytes());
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
        // The fixed-size path agrees: mean of the two members.
        let r = decode(&golden).unwrap();
        let m0: Fixed = r.to_fixed(0).unwrap();
        let m1: Fixed = r.to_fixed(1).unwrap();
        let x = [o[0], o[1], a[0]];
        assert_eq!(((m0.forward(&x) + m1.forward(&x)) / 2.0).to_bits(), want);
    }
}

type Fixed = r4_core::Mlp<3, 4, 1, { r4_core::param_count(3, 4, 1) }>;

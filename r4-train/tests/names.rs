//! The one name table: every named setting's `Display`, `FromStr`, JSON
//! (serde) and help agree, and messages name activations by it.

use r4_infer::{Activation, Named, OutputActivation, ShapeDesc, SoftRankKind};
use r4_train::online::QueryStrategy;
use r4_train::train::{Loss, WithinClass};

fn agree<T>()
where
    T: Named
        + std::str::FromStr
        + serde::Serialize
        + PartialEq
        + std::fmt::Debug
        + std::fmt::Display,
{
    assert_eq!(T::ALL.len(), T::NAMES.len());
    for (&v, &n) in T::ALL.iter().zip(T::NAMES) {
        assert_eq!(v.name(), n);
        assert_eq!(v.to_string(), n);
        assert_eq!(n.parse::<T>().ok(), Some(v), "{n}");
        assert_eq!(
            serde_json::to_value(v).unwrap(),
            serde_json::json!(n),
            "{n}"
        );
        assert!(!v.about().is_empty());
    }
    let e = "no-such-name".parse::<T>().err().map(|_| ());
    assert_eq!(e, Some(()));
}

fn agree_without_serde<T>()
where
    T: Named + std::str::FromStr + PartialEq + std::fmt::Debug + std::fmt::Display,
{
    for (&v, &n) in T::ALL.iter().zip(T::NAMES) {
        assert_eq!((v.to_string().as_str(), n.parse::<T>().ok()), (n, Some(v)));
    }
}

#[test]
fn every_named_setting_has_one_name_everywhere() {
    agree::<Loss>();
    agree::<WithinClass>();
    agree::<Activation>();
    agree::<OutputActivation>();
    agree::<SoftRankKind>();
    agree_without_serde::<QueryStrategy>();
    // The alias Python has always accepted.
    assert_eq!("bradley-terry".parse::<Loss>(), Ok(Loss::BradleyTerry));
    let e = "rmse_bt".parse::<Loss>().unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown loss `rmse_bt`; one of: rmse, rbrl, rbrl-fixed, bt, rmse-logistic, rmse-bt, rmse-scaled"
    );
}

#[test]
fn shape_messages_name_a_softplus_output() {
    use r4_core::mlp::{HiddenAct, OutputAct};
    let d = ShapeDesc {
        inputs: 3,
        hidden: [8, 0, 0, 0],
        depth: 1,
        hidden_act: HiddenAct::Relu,
        output_act: OutputAct::Softplus,
    };
    assert_eq!(d.to_string(), "3-8-1 (relu, softplus output)");
    let d = ShapeDesc {
        hidden_act: HiddenAct::LeakyRelu,
        output_act: OutputAct::Tanh,
        ..d
    };
    assert_eq!(d.to_string(), "3-8-1 (leaky-relu, tanh output)");
}

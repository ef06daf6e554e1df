//! ONNX export: the reward as an ONNX graph (opset 13, IR version 7), one
//! dynamic batch dimension.
//!
//! Inputs `obs` `[N, obs_dim]` and, when the model reads actions, `act`
//! `[N, act_dim]` (float32); output `reward` `[N]`. The graph computes what
//! r4 computes, in the same order of operations: `x = concat(obs, act)`,
//! `z = (x − mean) · inv_std`, per member `Gemm`/`Relu` (or `LeakyRelu`,
//! alpha 0.01) layers and the output `Gemm` (then `Tanh` or `Softplus` for
//! such an output) times `output_scale`, the members' sum divided by their count, plus
//! `output_shift`. Runtimes sum the products in their own order (and may fuse
//! multiply-adds), so results agree with r4 to rounding, not bit for bit.
//!
//! The protobuf is written directly (the few messages and fields of
//! `onnx.proto3` the graph needs).
//!
//! ```
//! let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../r4-infer/tests/data/golden.r4"))?;
//! let owned = r4_infer::OwnedModel::from_bytes(&bytes)?;
//! let onnx = r4_train::convert::onnx::encode(&owned.model())?;
//! assert!(onnx.len() > 100);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use r4_infer::{Activation, InferError, Model, OutputActivation};

use super::member_layers;

/// The ONNX opset the graph uses.
pub const OPSET: i64 = 13;
/// The IR version written (the one that goes with opset 13).
pub const IR_VERSION: i64 = 7;

const FLOAT: i64 = 1;
const INT64: i64 = 7;

/// Protobuf writer: fields of one message.
#[derive(Default)]
struct Msg(Vec<u8>);

impl Msg {
    fn varint(&mut self, mut v: u64) {
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.0.push(b);
                break;
            }
            self.0.push(b | 0x80);
        }
    }
    fn key(&mut self, field: u32, wire: u8) {
        self.varint(((field as u64) << 3) | wire as u64);
    }
    fn int(&mut self, field: u32, v: i64) -> &mut Self {
        self.key(field, 0);
        self.varint(v as u64);
        self
    }
    fn float(&mut self, field: u32, v: f32) -> &mut Self {
        self.key(field, 5);
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn bytes(&mut self, field: u32, b: &[u8]) -> &mut Self {
        self.key(field, 2);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
        self
    }
    fn str(&mut self, field: u32, s: &str) -> &mut Self {
        self.bytes(field, s.as_bytes())
    }
    fn msg(&mut self, field: u32, m: &Msg) -> &mut Self {
        self.bytes(field, &m.0)
    }
}

/// An initializer (TensorProto) of `dims` and ONNX `data_type`, its values
/// as little-endian bytes.
fn tensor(name: &str, dims: &[usize], data_type: i64, raw: Vec<u8>) -> Msg {
    let mut t = Msg::default();
    for &d in dims {
        t.int(1, d as i64);
    }
    t.int(2, data_type).str(8, name).bytes(9, &raw);
    t
}

fn tensor_f32(name: &str, dims: &[usize], v: &[f32]) -> Msg {
    tensor(
        name,
        dims,
        FLOAT,
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    )
}

fn tensor_i64(name: &str, dims: &[usize], v: &[i64]) -> Msg {
    tensor(
        name,
        dims,
        INT64,
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    )
}

/// A NodeProto.
fn node(op: &str, name: &str, inputs: &[&str], outputs: &[&str], attrs: &[Msg]) -> Msg {
    let mut n = Msg::default();
    for i in inputs {
        n.str(1, i);
    }
    for o in outputs {
        n.str(2, o);
    }
    n.str(3, name).str(4, op);
    for a in attrs {
        n.msg(5, a);
    }
    n
}

fn attr_int(name: &str, v: i64) -> Msg {
    let mut a = Msg::default();
    a.str(1, name).int(3, v).int(20, 2);
    a
}

fn attr_float(name: &str, v: f32) -> Msg {
    let mut a = Msg::default();
    a.str(1, name).float(2, v).int(20, 1);
    a
}

/// A float tensor ValueInfoProto with a symbolic batch dimension `N`.
fn value_info(name: &str, dims: &[Option<usize>]) -> Msg {
    let mut shape = Msg::default();
    for d in dims {
        let mut dim = Msg::default();
        match d {
            Some(v) => dim.int(1, *v as i64),
            None => dim.str(2, "N"),
        };
        shape.msg(1, &dim);
    }
    let mut tensor = Msg::default();
    tensor.int(1, FLOAT).msg(2, &shape);
    let mut ty = Msg::default();
    ty.msg(1, &tensor);
    let mut v = Msg::default();
    v.str(1, name).msg(2, &ty);
    v
}

/// The model as an ONNX file's bytes.
pub fn encode(model: &Model<'_>) -> Result<Vec<u8>, InferError> {
    let spec = model.spec();
    let (od, ad) = (spec.obs_dim as usize, spec.act_dim as usize);
    let uses_action = spec.uses_action && ad > 0;
    let d = od + if uses_action { ad } else { 0 };
    let (mean, inv_std) = model.normalization();
    let mut graph = Msg::default();
    let mut nodes = Vec::new();
    let mut inits = vec![
        tensor_f32("mean", &[d], mean),
        tensor_f32("inv_std", &[d], inv_std),
    ];
    let x = if uses_action {
        nodes.push(node(
            "Concat",
            "concat",
            &["obs", "act"],
            &["x"],
            &[attr_int("axis", 1)],
        ));
        "x"
    } else {
        "obs"
    };
    nodes.push(node("Sub", "center", &[x, "mean"], &["xc"], &[]));
    nodes.push(node("Mul", "normalize", &["xc", "inv_std"], &["z"], &[]));
    let k = model.members();
    let mut outs = Vec::with_capacity(k);
    for m in 0..k {
        let layers = member_layers(model, m)?;
        let mut h = "z".to_string();
        for (l, (fan_in, fan_out, w, b)) in layers.iter().enumerate() {
            let (wn, bn, y) = (
                format!("m{m}_w{l}"),
                format!("m{m}_b{l}"),
                format!("m{m}_y{l}"),
            );
            inits.push(tensor_f32(&wn, &[*fan_in, *fan_out], w));
            inits.push(tensor_f32(&bn, &[*fan_out], b));
            nodes.push(node(
                "Gemm",
                &format!("m{m}_gemm{l}"),
                &[&h, &wn, &bn],
                &[&y],
                &[attr_float("alpha", 1.0), attr_float("beta", 1.0)],
            ));
            h = y;
            if l + 1 < layers.len() {
                let r = format!("m{m}_h{l}");
                nodes.push(match spec.activation {
                    Activation::LeakyRelu => node(
                        "LeakyRelu",
                        &format!("m{m}_leaky_relu{l}"),
                        &[&h],
                        &[&r],
                        &[attr_float("alpha", r4_infer::r4_core::mlp::LEAKY_SLOPE)],
                    ),
                    _ => node("Relu", &format!("m{m}_relu{l}"), &[&h], &[&r], &[]),
                });
                h = r;
            }
        }
        let out_op = match spec.output_activation {
            OutputActivation::Tanh => Some("Tanh"),
            OutputActivation::Softplus => Some("Softplus"),
            _ => None,
        };
        if let Some(op) = out_op {
            let t = format!("m{m}_{}", op.to_lowercase());
            nodes.push(node(op, &t, &[&h], &[&t], &[]));
            h = t;
        }
        let out = format!("m{m}_out");
        nodes.push(node(
            "Mul",
            &format!("m{m}_scale"),
            &[&h, "scale"],
            &[&out],
            &[],
        ));
        outs.push(out);
    }
    inits.push(tensor_f32("scale", &[], &[spec.output_scale]));
    let refs: Vec<&str> = outs.iter().map(String::as_str).collect();
    let mut last = if k == 1 {
        refs[0].to_string()
    } else {
        nodes.push(node("Sum", "sum", &refs, &["sum"], &[]));
        inits.push(tensor_f32("count", &[], &[k as f32]));
        nodes.push(node("Div", "mean", &["sum", "count"], &["avg"], &[]));
        "avg".to_string()
    };
    if spec.output_shift != 0.0 {
        inits.push(tensor_f32("shift", &[], &[spec.output_shift]));
        nodes.push(node("Add", "shift", &[&last, "shift"], &["shifted"], &[]));
        last = "shifted".into();
    }
    inits.push(tensor_i64("flat", &[1], &[-1]));
    nodes.push(node(
        "Reshape",
        "flatten",
        &[&last, "flat"],
        &["reward"],
        &[],
    ));
    for n in &nodes {
        graph.msg(1, n);
    }
    graph.str(2, "r4_reward");
    for t in &inits {
        graph.msg(5, t);
    }
    graph.msg(11, &value_info("obs", &[None, Some(od)]));
    if uses_action {
        graph.msg(11, &value_info("act", &[None, Some(ad)]));
    }
    graph.msg(12, &value_info("reward", &[None]));
    let mut opset = Msg::default();
    opset.str(1, "").int(2, OPSET);
    let mut m = Msg::default();
    m.int(1, IR_VERSION)
        .str(2, "r4")
        .str(3, env!("CARGO_PKG_VERSION"))
        .msg(7, &graph)
        .msg(8, &opset);
    Ok(m.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_are_protobuf_varints() {
        let mut m = Msg::default();
        m.varint(1);
        m.varint(300);
        m.varint(u64::MAX);
        assert_eq!(&m.0[..3], &[0x01, 0xAC, 0x02]);
        assert_eq!(m.0.len(), 3 + 10);
        let mut k = Msg::default();
        k.int(1, -1);
        // Field 1, varint; -1 as a 10-byte two's-complement varint.
        assert_eq!(k.0[0], 0x08);
        assert_eq!(k.0.len(), 11);
    }
}

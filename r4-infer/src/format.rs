//! Encoding and decoding of the `.r4` byte layout.

use r4_core::{Mlp, MlpShape};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

use crate::error::{InferError, ShapeDesc};
use crate::model::Model;
use crate::notes::TrainNotes;
use crate::spec::{Activation, ModelSpec, OutputActivation, SoftRankSpec, TrainInfo};

/// The first four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"R4RM";
/// The newest format version this library writes and reads.
pub const FORMAT_VERSION: u16 = 4;
/// The oldest format version this library reads (and writes, for models
/// that version holds: see [`ModelSpec::format_version`]).
pub const MIN_FORMAT_VERSION: u16 = 1;
/// Bytes before the payload: magic, version, payload length.
pub const HEADER_LEN: usize = 10;
/// Bytes of the trailing CRC-32.
pub const CRC_LEN: usize = 4;

/// CRC-32/ISO-HDLC (the zlib / PNG / Ethernet CRC), slice-by-16 tables.
pub const CRC32: crc::Crc<u32, crc::Table<16>> =
    crc::Crc::<u32, crc::Table<16>>::new(&crc::CRC_32_ISO_HDLC);

/// The pieces of a model to encode.
#[derive(Debug, Clone, Copy)]
pub struct ModelParts<'a> {
    /// The description.
    pub spec: ModelSpec,
    /// Per-input mean (length `spec.input_dim()`).
    pub input_mean: &'a [f32],
    /// Per-input inverse standard deviation (length `spec.input_dim()`).
    pub input_inv_std: &'a [f32],
    /// Every member's flat parameters, member after member
    /// (`spec.members × param_count`), in r4-core's documented order.
    pub params: &'a [f32],
}

/// The spec as format version 1 stores it: [`ModelSpec`] without
/// `output_activation` (always linear there).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct SpecV1 {
    obs_dim: u32,
    act_dim: u32,
    uses_action: bool,
    depth: u8,
    hidden: [u32; r4_core::mlp::MAX_HIDDEN_LAYERS],
    activation: Activation,
    output_scale: f32,
    output_shift: f32,
    gamma: f64,
    num_classes: u32,
    members: u32,
    soft_rank: SoftRankSpec,
    train: TrainInfo,
}

impl From<SpecV1> for ModelSpec {
    fn from(s: SpecV1) -> Self {
        Self {
            obs_dim: s.obs_dim,
            act_dim: s.act_dim,
            uses_action: s.uses_action,
            depth: s.depth,
            hidden: s.hidden,
            activation: s.activation,
            output_activation: OutputActivation::Linear,
            output_scale: s.output_scale,
            output_shift: s.output_shift,
            gamma: s.gamma,
            num_classes: s.num_classes,
            members: s.members,
            soft_rank: s.soft_rank,
            train: s.train,
            notes: TrainNotes::default(),
        }
    }
}

impl From<&ModelSpec> for SpecV1 {
    fn from(s: &ModelSpec) -> Self {
        Self {
            obs_dim: s.obs_dim,
            act_dim: s.act_dim,
            uses_action: s.uses_action,
            depth: s.depth,
            hidden: s.hidden,
            activation: s.activation,
            output_scale: s.output_scale,
            output_shift: s.output_shift,
            gamma: s.gamma,
            num_classes: s.num_classes,
            members: s.members,
            soft_rank: s.soft_rank,
            train: s.train,
        }
    }
}

#[derive(Deserialize)]
struct PayloadIn<'a, S> {
    spec: S,
    #[serde(borrow)]
    _pad: &'a [u8],
    #[serde(borrow)]
    floats: &'a [u8],
}

#[derive(Serialize)]
struct PayloadOut<'a, S> {
    spec: S,
    pad: Bytes<'a>,
    floats: FloatBytes<'a>,
}

/// The spec in the layout of the version it is written as.
#[derive(Serialize)]
#[serde(untagged)]
enum SpecOut {
    V1(SpecV1),
    V2(ModelSpec),
}

impl SpecOut {
    fn of(spec: &ModelSpec) -> Self {
        if spec.format_version() == 1 {
            Self::V1(SpecV1::from(spec))
        } else {
            Self::V2(*spec)
        }
    }
}

struct Bytes<'a>(&'a [u8]);

impl Serialize for Bytes<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

/// Serialises floats as postcard bytes (varint length, then raw LE bytes)
/// without building a byte buffer.
struct FloatBytes<'a>([&'a [f32]; 3]);

impl FloatBytes<'_> {
    fn count(&self) -> usize {
        self.0.iter().map(|s| s.len()).sum()
    }
}

impl Serialize for FloatBytes<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(4 * self.count()))?;
        for part in self.0 {
            for v in part {
                for b in v.to_le_bytes() {
                    seq.serialize_element(&b)?;
                }
            }
        }
        seq.end()
    }
}

const fn varint_len(mut v: usize) -> usize {
    let mut n = 1;
    while v >= 0x80 {
        v >>= 7;
        n += 1;
    }
    n
}

fn check_parts(parts: &ModelParts<'_>) -> Result<usize, InferError> {
    parts.spec.validate()?;
    let d = parts.spec.input_dim();
    let len = |what, expected: usize, found: usize| {
        if expected == found {
            Ok(())
        } else {
            Err(InferError::InputLength {
                what,
                expected,
                found,
            })
        }
    };
    len("input mean", d, parts.input_mean.len())?;
    len("input inverse std", d, parts.input_inv_std.len())?;
    let p = parts.spec.members as usize * parts.spec.params_per_member()?;
    len("parameters", p, parts.params.len())?;
    let mut index = 0;
    for part in [parts.input_mean, parts.input_inv_std, parts.params] {
        if let Some(i) = part.iter().position(|v| !v.is_finite()) {
            return Err(InferError::NonFiniteWeight { index: index + i });
        }
        index += part.len();
    }
    Ok(2 * d + p)
}

/// Bytes of the training notes after the floats (none before version 4).
fn notes_len(spec: &ModelSpec) -> Result<usize, InferError> {
    if spec.format_version() < 4 {
        return Ok(0);
    }
    let mut buf = [0u8; 64];
    Ok(postcard::to_slice(&spec.notes, &mut buf)
        .map_err(|_| InferError::InvalidSpec("training notes do not serialise"))?
        .len())
}

/// (spec bytes, pad length, payload length)
fn layout(parts: &ModelParts<'_>, floats: usize) -> Result<(usize, usize, usize), InferError> {
    let mut buf = [0u8; 256];
    let spec_len = postcard::to_slice(&SpecOut::of(&parts.spec), &mut buf)
        .map_err(|_| InferError::InvalidSpec("spec does not serialise"))?
        .len();
    let fbytes = 4 * floats;
    let before = HEADER_LEN + spec_len + 1 + varint_len(fbytes);
    let pad = (4 - before % 4) % 4;
    Ok((
        spec_len,
        pad,
        spec_len + 1 + pad + varint_len(fbytes) + fbytes + notes_len(&parts.spec)?,
    ))
}

/// Size in bytes of the encoded model.
pub fn encoded_len(parts: &ModelParts<'_>) -> Result<usize, InferError> {
    let floats = check_parts(parts)?;
    let (_, _, payload) = layout(parts, floats)?;
    Ok(HEADER_LEN + payload + CRC_LEN)
}

/// Encodes into `out` (no allocation) and returns the number of bytes written.
///
/// Errors on inconsistent parts (lengths, non-finite values, invalid spec) or
/// when `out` is shorter than [`encoded_len`] ([`InferError::CapacityTooSmall`]).
pub fn encode_into(parts: &ModelParts<'_>, out: &mut [u8]) -> Result<usize, InferError> {
    let floats = check_parts(parts)?;
    let (_, pad, payload_len) = layout(parts, floats)?;
    let total = HEADER_LEN + payload_len + CRC_LEN;
    if out.len() < total {
        return Err(InferError::CapacityTooSmall {
            needed: total,
            found: out.len(),
        });
    }
    let payload_len_u32 = u32::try_from(payload_len)
        .map_err(|_| InferError::InvalidSpec("model larger than 4 GiB"))?;
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&parts.spec.format_version().to_le_bytes());
    out[6..10].copy_from_slice(&payload_len_u32.to_le_bytes());
    let zeros = [0u8; 3];
    let payload = PayloadOut {
        spec: SpecOut::of(&parts.spec),
        pad: Bytes(&zeros[..pad]),
        floats: FloatBytes([parts.input_mean, parts.input_inv_std, parts.params]),
    };
    let mut written = postcard::to_slice(&payload, &mut out[HEADER_LEN..HEADER_LEN + payload_len])
        .map_err(|_| InferError::Malformed("payload does not serialise"))?
        .len();
    if parts.spec.format_version() >= 4 {
        let at = HEADER_LEN + written;
        written += postcard::to_slice(&parts.spec.notes, &mut out[at..HEADER_LEN + payload_len])
            .map_err(|_| InferError::Malformed("training notes do not serialise"))?
            .len();
    }
    if written != payload_len {
        return Err(InferError::Malformed(
            "payload length changed while encoding",
        ));
    }
    let crc = CRC32.checksum(&out[..HEADER_LEN + payload_len]);
    out[HEADER_LEN + payload_len..total].copy_from_slice(&crc.to_le_bytes());
    Ok(total)
}

/// A decoded, fully validated model whose floats still live in the input
/// bytes (little-endian).
#[derive(Debug, Clone, Copy)]
pub struct ModelRef<'a> {
    spec: ModelSpec,
    shape: MlpShape,
    floats: &'a [u8],
    encoded_len: usize,
    version: u16,
}

/// Decodes and validates a model file: magic, version, length, CRC-32, the
/// payload, the spec, the float count and that every float is finite.
///
/// Bytes after the declared end (for example the rest of a flash partition)
/// are ignored; [`ModelRef::encoded_len`] tells where the model ends.
///
/// ```
/// use r4_infer::{decode, InferError};
/// assert_eq!(decode(b"not a model").unwrap_err(), InferError::BadMagic);
/// assert!(matches!(decode(b"R4RM").unwrap_err(), InferError::Truncated { .. }));
/// ```
pub fn decode(bytes: &[u8]) -> Result<ModelRef<'_>, InferError> {
    let head = bytes.len().min(4);
    if bytes[..head] != MAGIC[..head] {
        return Err(InferError::BadMagic);
    }
    if bytes.len() < HEADER_LEN + CRC_LEN {
        return Err(InferError::Truncated {
            needed: HEADER_LEN + CRC_LEN,
            found: bytes.len(),
        });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if !(MIN_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(InferError::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let payload_len = u32::from_le_bytes([bytes[6], bytes[7], bytes[8], bytes[9]]) as usize;
    let total = HEADER_LEN
        .checked_add(payload_len)
        .and_then(|v| v.checked_add(CRC_LEN))
        .ok_or(InferError::Truncated {
            needed: usize::MAX,
            found: bytes.len(),
        })?;
    if bytes.len() < total {
        return Err(InferError::Truncated {
            needed: total,
            found: bytes.len(),
        });
    }
    let body_end = HEADER_LEN + payload_len;
    let stored = u32::from_le_bytes([
        bytes[body_end],
        bytes[body_end + 1],
        bytes[body_end + 2],
        bytes[body_end + 3],
    ]);
    let computed = CRC32.checksum(&bytes[..body_end]);
    if stored != computed {
        return Err(InferError::ChecksumMismatch { stored, computed });
    }
    let body = &bytes[HEADER_LEN..body_end];
    let (mut spec, floats, mut rest) = if version == 1 {
        let (p, rest): (PayloadIn<'_, SpecV1>, &[u8]) = postcard::take_from_bytes(body)
            .map_err(|_| InferError::Malformed("payload does not parse"))?;
        (ModelSpec::from(p.spec), p.floats, rest)
    } else {
        let (p, rest): (PayloadIn<'_, ModelSpec>, &[u8]) = postcard::take_from_bytes(body)
            .map_err(|_| InferError::Malformed("payload does not parse"))?;
        (p.spec, p.floats, rest)
    };
    if version >= 4 {
        let (notes, after): (TrainNotes, &[u8]) = postcard::take_from_bytes(rest)
            .map_err(|_| InferError::Malformed("training notes do not parse"))?;
        if notes.is_empty() {
            return Err(InferError::Malformed(
                "a version 4 file without training notes",
            ));
        }
        spec.notes = notes;
        rest = after;
    }
    if !rest.is_empty() {
        return Err(InferError::Malformed("bytes left after the payload"));
    }
    if version < spec.format_version() {
        return Err(InferError::Malformed(
            "an activation newer than the file's format version",
        ));
    }
    spec.validate()?;
    let shape = spec.shape()?;
    let expected = spec.float_count()?;
    if floats.len() % 4 != 0 || floats.len() / 4 != expected {
        return Err(InferError::FloatCount {
            expected,
            found: floats.len() / 4,
        });
    }
    if let Some(index) = floats
        .chunks_exact(4)
        .position(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
    {
        return Err(InferError::NonFiniteWeight { index });
    }
    Ok(ModelRef {
        spec,
        shape,
        floats,
        encoded_len: total,
        version,
    })
}

fn read_f32s(bytes: &[u8], out: &mut [f32]) {
    for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
        *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
}

impl<'a> ModelRef<'a> {
    /// The spec.
    pub const fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The network shape.
    pub const fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// The file's format version (1 to 4).
    pub const fn format_version(&self) -> u16 {
        self.version
    }

    /// Bytes the model occupies in the input.
    pub const fn encoded_len(&self) -> usize {
        self.encoded_len
    }

    /// Number of floats [`Self::load_into`] needs.
    pub fn float_count(&self) -> usize {
        self.floats.len() / 4
    }

    /// Copies member `member` into a fixed-size [`Mlp`], checking that the
    /// file's shape is exactly `I-H×L-1` with ReLU hidden layers; the
    /// model's output activation (linear, tanh or softplus) comes with it.
    ///
    /// ```
    /// let bytes = include_bytes!("../tests/data/golden.r4"); // 2 obs + 1 act, 4 hidden
    /// use r4_core::{Mlp, param_count};
    /// let m = r4_infer::decode(bytes).unwrap();
    /// let net: Mlp<3, 4, 1, { param_count(3, 4, 1) }> = m.to_fixed(0).unwrap();
    /// assert_eq!(net.forward(&[0.1, 0.2, 0.3]), m.load_into(&mut [0.0; 64]).unwrap().member_reward(0, &[0.1, 0.2], &[0.3]).unwrap());
    /// let wrong = m.to_fixed::<3, 5, 1, { param_count(3, 5, 1) }>(0);
    /// assert!(wrong.is_err());
    /// ```
    pub fn to_fixed<const I: usize, const H: usize, const L: usize, const P: usize>(
        &self,
        member: usize,
    ) -> Result<Mlp<I, H, L, P>, InferError> {
        let want = Mlp::<I, H, L, P>::shape()
            .with_activations(r4_core::mlp::HiddenAct::Relu, self.shape.output_act());
        if want != self.shape {
            return Err(InferError::ShapeMismatch {
                expected: ShapeDesc::of(&want),
                found: ShapeDesc::of(&self.shape),
            });
        }
        let members = self.spec.members as usize;
        if member >= members {
            return Err(InferError::NoSuchMember { member, members });
        }
        let mut m = Mlp::<I, H, L, P>::zeroed();
        read_f32s(&self.floats[..4 * I], &mut m.input_mean);
        read_f32s(&self.floats[4 * I..8 * I], &mut m.input_inv_std);
        let start = 4 * (2 * I + member * P);
        read_f32s(&self.floats[start..start + 4 * P], &mut m.params);
        m.output_scale = self.spec.output_scale;
        Ok(m.with_output_act(self.shape.output_act()))
    }

    /// Copies the floats into caller storage (at least [`Self::float_count`]
    /// values) and returns a runtime-shaped model over it.
    pub fn load_into<'s>(&self, storage: &'s mut [f32]) -> Result<Model<'s>, InferError> {
        let n = self.float_count();
        if storage.len() < n {
            return Err(InferError::CapacityTooSmall {
                needed: n,
                found: storage.len(),
            });
        }
        read_f32s(self.floats, &mut storage[..n]);
        Ok(Model::from_validated(self.spec, self.shape, &storage[..n]))
    }

    /// As [`Self::load_into`], into a `heapless::Vec` (cleared first).
    pub fn load_into_heapless<'s, const C: usize>(
        &self,
        storage: &'s mut heapless::Vec<f32, C>,
    ) -> Result<Model<'s>, InferError> {
        let n = self.float_count();
        storage.clear();
        if C < n {
            return Err(InferError::CapacityTooSmall {
                needed: n,
                found: C,
            });
        }
        storage
            .resize(n, 0.0)
            .map_err(|_| InferError::CapacityTooSmall {
                needed: n,
                found: C,
            })?;
        self.load_into(storage.as_mut_slice())
    }

    /// A runtime-shaped model that reads the floats in place, with no copy.
    ///
    /// Needs the floats 4-byte aligned in memory (the encoder places them at a
    /// file offset divisible by 4, so a buffer starting on a 4-byte boundary
    /// works) and a little-endian target; otherwise [`InferError::Misaligned`].
    pub fn borrow(&self) -> Result<Model<'a>, InferError> {
        if cfg!(target_endian = "big") {
            return Err(InferError::Misaligned);
        }
        let floats: &'a [f32] =
            bytemuck::try_cast_slice(self.floats).map_err(|_| InferError::Misaligned)?;
        Ok(Model::from_validated(self.spec, self.shape, floats))
    }
}

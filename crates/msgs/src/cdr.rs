//! CDR (XCDR1, as ROS 2 uses it) encoding with the 4-byte encapsulation
//! header, and a bounded decoder.
//!
//! # Why decoding is bounded
//! Sizes on the wire are not trusted:
//! * the whole payload is refused above [`MAX_PAYLOAD_BYTES`] before anything
//!   is parsed;
//! * strings: cdr-encoding 0.10 (`CdrDeserializer::deserialize_str`) takes the
//!   declared length's bytes out of the remaining input with a bounds check
//!   (`next_bytes` → `Error::Eof`) before building the `String`, so a string
//!   cannot allocate more than the input holds;
//! * sequences: cdr-encoding 0.10's `SequenceHelper` does not implement
//!   `SeqAccess::size_hint`, so serde's `Vec` visitor starts empty and grows
//!   only as elements are actually decoded; every element of every sequence
//!   type used here consumes at least one input byte, so a sequence declaring
//!   2³¹ elements fails with `Eof` after the few elements the input really
//!   holds. No pre-allocation from the declared count happens (checked by
//!   the `bounded_*` tests and by `tests/cdr_bounds.rs` with a counting
//!   allocator). If a future cdr-encoding adds a `size_hint`, those tests fail.

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation identifier + options of plain little-endian CDR (`CDR_LE`), as ROS 2 writes it.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation identifier + options of plain big-endian CDR (`CDR_BE`).
pub const ENCAPSULATION_CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];
/// Largest serialized payload [`decode`] accepts, bytes (1 MiB). The node's
/// messages are a few hundred bytes; anything near this is garbage or hostile.
pub const MAX_PAYLOAD_BYTES: usize = 1 << 20;
/// Trailing bytes after the message that [`decode`] tolerates: DDS pads the
/// serialized payload to a multiple of 4 (the count is in the options field).
const MAX_TRAILING_PADDING: usize = 3;

/// Errors of the message layer (CDR and conversions).
#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    /// The payload is larger than [`MAX_PAYLOAD_BYTES`].
    #[error("payload of {len} bytes exceeds the {max}-byte limit: refusing to decode (not a DVL-sized message)")]
    TooLarge {
        /// Payload length, bytes.
        len: usize,
        /// The limit, bytes.
        max: usize,
    },
    /// Shorter than the 4-byte encapsulation header.
    #[error("payload of {len} bytes is shorter than the 4-byte CDR encapsulation header")]
    TooShort {
        /// Payload length, bytes.
        len: usize,
    },
    /// Encapsulation other than plain CDR LE/BE (e.g. XCDR2 or parameter lists).
    #[error("unsupported CDR encapsulation {0:02x?}: only plain CDR (00 00 = BE, 00 01 = LE) as used by ROS 2 is supported")]
    UnsupportedEncapsulation([u8; 2]),
    /// The CDR body did not decode as the expected type (or could not be encoded).
    #[error("CDR body does not match the expected message type (wrong type, truncated or corrupt payload): {0}")]
    Cdr(#[from] cdr_encoding::Error),
    /// More bytes after the message than DDS padding explains.
    #[error("{extra} unexpected bytes after the message: payload is probably of a different (larger) type")]
    TrailingBytes {
        /// Bytes left over.
        extra: usize,
    },
}

/// Serializes `msg` as a complete ROS 2 payload: the little-endian CDR
/// encapsulation header [`ENCAPSULATION_CDR_LE`] followed by the CDR body
/// (alignment relative to the end of the header, no trailing padding — the
/// same bytes rosbag2 and `rosbags` store).
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, MsgError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg)?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&ENCAPSULATION_CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Deserializes a complete ROS 2 payload (encapsulation header + CDR body),
/// little- or big-endian. Refuses payloads above [`MAX_PAYLOAD_BYTES`], other
/// encapsulations, and more than 3 trailing bytes; see the module docs for
/// how declared lengths are bounded.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, MsgError> {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        return Err(MsgError::TooLarge { len: bytes.len(), max: MAX_PAYLOAD_BYTES });
    }
    let (header, body) = match bytes.split_first_chunk::<4>() {
        Some(split) => split,
        None => return Err(MsgError::TooShort { len: bytes.len() }),
    };
    let (value, used) = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body)?,
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body)?,
        id => return Err(MsgError::UnsupportedEncapsulation(id)),
    };
    let extra = body.len().saturating_sub(used);
    if extra > MAX_TRAILING_PADDING {
        return Err(MsgError::TrailingBytes { extra });
    }
    Ok(value)
}

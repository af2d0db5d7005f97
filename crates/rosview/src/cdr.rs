//! CDR encoding: the 4-byte encapsulation header, then the message in little-endian CDR
//! (`cdr-encoding` over serde), into a buffer the caller reuses.
//!
//! The header `00 01 00 00` says "CDR, little-endian" (representation identifier
//! `CDR_LE = 0x0001`, options `0x0000`), as every ROS 2 RMW writes it. Alignment is counted from
//! the byte after the header: a `u32` on a multiple of 4, an `f64` on a multiple of 8 (classic
//! CDR, as Fast-CDR writes it for ROS 2), padding bytes zero, no padding after the last field.

use serde::Serialize;

/// The encapsulation header of little-endian CDR.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a message could not be encoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CdrError {
    /// What the encoder said.
    pub reason: String,
}

impl core::fmt::Display for CdrError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "CDR encoding failed: {}", self.reason)
    }
}

impl std::error::Error for CdrError {}

/// Writes `msg` as a CDR payload (header and body) into `out`, which is cleared first. Once
/// `out` has grown to the largest message, this allocates nothing.
///
/// # Errors
/// [`CdrError`] if the serializer refuses the value (a sequence of unknown length; none of the
/// types of [`crate::msg`] has one).
pub fn encode_into<T: Serialize>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.clear();
    out.extend_from_slice(&ENCAPSULATION_CDR_LE);
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut *out, msg).map_err(|e| CdrError {
        reason: e.to_string(),
    })
}

/// [`encode_into`] into a new buffer.
///
/// # Errors
/// As [`encode_into`].
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::new();
    encode_into(msg, &mut out)?;
    Ok(out)
}

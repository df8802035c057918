//! The one error type of the core.
//!
//! `Error` is `Copy`, needs no allocation and maps 1:1 onto the C status codes of the
//! `capi` layer: the discriminant is the code, `0` is reserved for success, and a code
//! once given is never reused for another meaning.

use core::fmt;

/// Everything that can go wrong in the core. The discriminant is the C status code.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u32)]
pub enum Error {
    /// A configuration value is out of its documented range (see the config's `validate`).
    InvalidConfig = 1,
    /// A caller-provided buffer has the wrong length for the configuration.
    BufferSize = 2,
    /// The scan holds no points at all (`n == 0` at the C boundary).
    EmptyScan = 3,
    /// The scan holds points, but none is finite and inside the projection window.
    NoValidPoints = 4,
    /// The range-scaled normalization found no usable scale (median range zero or not finite).
    DegenerateScale = 5,
    /// The network produced NaN or infinity, or a matrix given to `so3` holds one (also the
    /// direct alignment's fit, which finite frame images cannot make non-finite).
    NonFinite = 6,
    /// The network's rotation block (a matrix given to `so3`) is numerically rank deficient:
    /// no unique rotation is near it.
    RankDeficient = 7,
    /// The scan holds more points than the capacity set at init (`max_points`; nothing was
    /// projected).
    ScanTooLarge = 8,
    /// The scan's timestamp is not after the previous accepted scan's (nothing was projected).
    TimeBackwards = 9,
    /// The model could not be read or parsed (missing file, corrupt bytes, not ONNX).
    ModelUnreadable = 10,
    /// The model parsed but breaks the contract: version, metadata, input/output names or
    /// shapes differ from the projection configuration it is asked to serve.
    ModelMismatch = 11,
    /// The runtime failed while running the network (the state is kept as before the frame).
    Inference = 12,
    /// The handle's frame arena is too small. At init (`lidarpose_new`'s warm-up inferences
    /// run in it) nothing was created, and `last_error` gives the size the model and config
    /// need (`lidarpose_arena_bytes_needed`). In a frame, the frame was served from the
    /// system allocator and its result discarded; the state is kept as before the frame.
    ArenaExhausted = 13,
    /// A required pointer argument was null (C ABI).
    NullPointer = 14,
    /// A panic was caught at the C boundary; the handle should be freed.
    Panic = 15,
    /// An allocation at init failed: the configuration asks for more memory than the system
    /// gives (nothing was created; the limits are in the config's docs).
    OutOfMemory = 16,
    /// The model file's SHA-256 differs from the expected digest in the configuration: a
    /// corrupt or substituted model (nothing was created).
    ModelDigestMismatch = 17,
    /// The scan's timestamp is `u64::MAX`, or more than the engine's `MAX_SCAN_INTERVAL_NS`
    /// (60 s) after the previous accepted scan's: a clock jump, refused so that it cannot
    /// lock the stream (nothing was projected; a reset starts a new sequence at any time).
    TimeJump = 18,
    /// Every one of the process's 64 per-handle frame arenas (`MAX_ARENAS`) is held by a live
    /// handle: free one first (nothing was created).
    TooManyHandles = 19,
    /// The model's input modality (`lidarpose.modality`: depth projections or range, slope
    /// and elevation images) differs from the configuration's (nothing was created; the
    /// detail names both).
    ModalityMismatch = 20,
}

impl Error {
    /// Every variant, in code order.
    pub const ALL: [Error; 20] = [
        Error::InvalidConfig,
        Error::BufferSize,
        Error::EmptyScan,
        Error::NoValidPoints,
        Error::DegenerateScale,
        Error::NonFinite,
        Error::RankDeficient,
        Error::ScanTooLarge,
        Error::TimeBackwards,
        Error::ModelUnreadable,
        Error::ModelMismatch,
        Error::Inference,
        Error::ArenaExhausted,
        Error::NullPointer,
        Error::Panic,
        Error::OutOfMemory,
        Error::ModelDigestMismatch,
        Error::TimeJump,
        Error::TooManyHandles,
        Error::ModalityMismatch,
    ];

    /// The numeric status code (never 0, which means success at the C boundary).
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The error with this status code, if any.
    pub fn from_code(code: u32) -> Option<Error> {
        Error::ALL.iter().copied().find(|e| e.code() == code)
    }

    /// A short, static, human-readable description, NUL-terminated for the C ABI.
    pub const fn as_cstr(self) -> &'static core::ffi::CStr {
        match self {
            Error::InvalidConfig => c"configuration value out of range",
            Error::BufferSize => c"buffer length does not match the configuration",
            Error::EmptyScan => c"scan holds no points",
            Error::NoValidPoints => c"no finite point inside the projection window",
            Error::DegenerateScale => c"range scale is zero or not finite",
            Error::NonFinite => c"matrix holds NaN or infinity",
            Error::RankDeficient => c"matrix is rank deficient",
            Error::ScanTooLarge => c"scan holds more points than the capacity set at init",
            Error::TimeBackwards => c"scan timestamp is not after the previous scan's",
            Error::ModelUnreadable => c"model file could not be read or parsed",
            Error::ModelMismatch => c"model does not match the contract or the projection",
            Error::Inference => c"network inference failed",
            Error::ArenaExhausted => c"frame arena exhausted",
            Error::NullPointer => c"null pointer argument",
            Error::Panic => c"internal panic caught at the C boundary",
            Error::OutOfMemory => c"out of memory at init",
            Error::ModelDigestMismatch => c"model SHA-256 differs from the expected digest",
            Error::TimeJump => c"scan timestamp jumps more than 60 s ahead, or is the largest",
            Error::TooManyHandles => c"every per-handle frame arena is in use",
            Error::ModalityMismatch => c"model modality differs from the configuration's",
        }
    }

    /// [`Error::as_cstr`] as a `str` (the texts are ASCII).
    pub fn as_str(self) -> &'static str {
        self.as_cstr().to_str().unwrap_or("")
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::error::Error for Error {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_are_unique() {
        for (i, e) in Error::ALL.iter().enumerate() {
            assert_eq!(e.code() as usize, i + 1, "codes are dense from 1");
            assert_eq!(Error::from_code(e.code()), Some(*e));
        }
        assert_eq!(Error::from_code(0), None);
        assert_eq!(Error::from_code(Error::ALL.len() as u32 + 1), None);
    }
}

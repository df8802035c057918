//! Generated from `Error`'s list (core/src/error.rs) by the test
//! `capi::tests::status_is_generated_from_error`: do not edit.

use crate::error::Error;

/// Status of every call. The numbers are the core's `Error` codes; 0 is success. A code is
/// never reused for another meaning.
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// Success.
    Ok = 0,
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

impl From<Error> for Status {
    fn from(e: Error) -> Status {
        match e {
            Error::InvalidConfig => Status::InvalidConfig,
            Error::BufferSize => Status::BufferSize,
            Error::EmptyScan => Status::EmptyScan,
            Error::NoValidPoints => Status::NoValidPoints,
            Error::DegenerateScale => Status::DegenerateScale,
            Error::NonFinite => Status::NonFinite,
            Error::RankDeficient => Status::RankDeficient,
            Error::ScanTooLarge => Status::ScanTooLarge,
            Error::TimeBackwards => Status::TimeBackwards,
            Error::ModelUnreadable => Status::ModelUnreadable,
            Error::ModelMismatch => Status::ModelMismatch,
            Error::Inference => Status::Inference,
            Error::ArenaExhausted => Status::ArenaExhausted,
            Error::NullPointer => Status::NullPointer,
            Error::Panic => Status::Panic,
            Error::OutOfMemory => Status::OutOfMemory,
            Error::ModelDigestMismatch => Status::ModelDigestMismatch,
            Error::TimeJump => Status::TimeJump,
            Error::TooManyHandles => Status::TooManyHandles,
            Error::ModalityMismatch => Status::ModalityMismatch,
        }
    }
}

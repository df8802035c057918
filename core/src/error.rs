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
    /// The scan holds no points at all.
    EmptyScan = 3,
    /// The scan holds points, but none is finite and inside the projection window.
    NoValidPoints = 4,
    /// The range-scaled normalization found no usable scale (median range zero or not finite).
    DegenerateScale = 5,
    /// A matrix given to `so3` holds NaN or infinity.
    NonFinite = 6,
    /// A matrix given to `so3` is (numerically) rank deficient: no unique rotation is near it.
    RankDeficient = 7,
}

impl Error {
    /// Every variant, in code order.
    pub const ALL: [Error; 7] = [
        Error::InvalidConfig,
        Error::BufferSize,
        Error::EmptyScan,
        Error::NoValidPoints,
        Error::DegenerateScale,
        Error::NonFinite,
        Error::RankDeficient,
    ];

    /// The numeric status code (never 0, which means success at the C boundary).
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The error with this status code, if any.
    pub fn from_code(code: u32) -> Option<Error> {
        Error::ALL.iter().copied().find(|e| e.code() == code)
    }

    /// A short, static, human-readable description.
    pub const fn as_str(self) -> &'static str {
        match self {
            Error::InvalidConfig => "configuration value out of range",
            Error::BufferSize => "buffer length does not match the configuration",
            Error::EmptyScan => "scan holds no points",
            Error::NoValidPoints => "no finite point inside the projection window",
            Error::DegenerateScale => "range scale is zero or not finite",
            Error::NonFinite => "matrix holds NaN or infinity",
            Error::RankDeficient => "matrix is rank deficient",
        }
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

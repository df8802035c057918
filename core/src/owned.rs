//! Owned storage for host builds (feature `std`), allocated fallibly at init: a refused
//! allocation is [`Error::OutOfMemory`], never an abort.

use crate::error::Error;
use std::vec::Vec;

/// `len` copies of `value`, or `OutOfMemory`.
pub(crate) fn filled<T: Clone>(len: usize, value: T) -> Result<Vec<T>, Error> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| Error::OutOfMemory)?;
    v.resize(len, value);
    Ok(v)
}

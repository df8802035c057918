//! Reading MCAP recordings (being written; see issue #6).

//! An uncompressed chunk, checked whole by this reader itself.
//!
//! The `mcap` crate's linear reader subtracts each record's length from the chunk's
//! remaining size without checking it first: a record that runs past the chunk's
//! `compressed_size` overflows (a panic with overflow checks, a wrapped count without). So
//! an uncompressed chunk does not go through it: its records, which are in the file as they
//! are, are read here (at most the chunk record's length: bytes the file has), each record's
//! length is checked against what remains of the chunk, and the CRC (when the writer stored
//! one) is computed here, before any record is handed on.

/// CRC-32 (IEEE 802.3, reflected, as MCAP uses) lookup table.
const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// The CRC-32 of `data`.
pub(super) fn crc32(data: &[u8]) -> u32 {
    !data.iter().fold(!0u32, |c, &b| {
        CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8)
    })
}

/// Checks the CRC (`crc`, 0: none stored) of an uncompressed chunk's records (`data`: its
/// `compressed_size` bytes), then each record's length against what remains, calling
/// `check` with each record (opcode, body) in turn. Nothing is handed on here: the caller
/// delivers the records only once this returned `Ok`. `Err`: what is wrong, for the chunk's
/// error.
pub(super) fn check_records(
    data: &[u8],
    crc: u32,
    mut check: impl FnMut(u8, &[u8]) -> Result<(), String>,
) -> Result<(), String> {
    if crc != 0 {
        let calculated = crc32(data);
        if calculated != crc {
            return Err(format!(
                "chunk CRC mismatch: stored {crc:#010x}, calculated {calculated:#010x}"
            ));
        }
    }
    let mut pos = 0usize;
    while pos < data.len() {
        let left = data.len() - pos;
        if left < 9 {
            return Err(format!(
                "{left} bytes at byte {pos} of the chunk's records: too few for a record's \
                 opcode and length"
            ));
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&data[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len);
        if len > (left - 9) as u64 {
            return Err(format!(
                "record (opcode {:#04x}) at byte {pos} of the chunk's records claims {len} \
                 bytes, but only {} remain in the chunk",
                data[pos],
                left - 9
            ));
        }
        // Fits in the slice above, hence in usize.
        let len = len as usize;
        check(data[pos], &data[pos + 9..pos + 9 + len])?;
        pos += 9 + len;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_is_the_ieee_one() {
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn a_record_past_the_chunk_is_an_error() {
        let mut data = vec![0x05];
        data.extend(30u64.to_le_bytes());
        data.extend([0; 29]);
        let e = check_records(&data, 0, |_, _| Ok(())).unwrap_err();
        assert!(
            e.contains("claims 30 bytes") && e.contains("29 remain"),
            "{e}"
        );
        data.push(0);
        let mut seen = Vec::new();
        check_records(&data, crc32(&data), |op, body| {
            seen.push((op, body.len()));
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, [(0x05, 30)]);
        assert!(check_records(&data, 1, |_, _| Ok(()))
            .unwrap_err()
            .contains("CRC"));
    }
}

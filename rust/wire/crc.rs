//! CRC-32C (Castagnoli, polynomial 0x1EDC6F41 reflected, init and final xor 0xFFFFFFFF), the
//! checksum that ends every frame.
//!
//! On x86-64 with SSE4.2 the `crc32` instruction computes exactly this CRC eight bytes at a
//! time (about ten times the table's speed: the CRC is then a small part of decoding a
//! frame); everywhere else the `crc` crate's slice-by-16 table. Both give the same value
//! (tested on random data).

use ::crc::{Crc, Table, CRC_32_ISCSI};

const CASTAGNOLI: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISCSI);

/// CRC-32C of `bytes`.
#[inline]
pub fn crc32c(bytes: &[u8]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("sse4.2") {
            // SAFETY: the CPU supports SSE4.2 (checked just above).
            return unsafe { crc32c_sse42(bytes) };
        }
    }
    crc32c_table(bytes)
}

/// CRC-32C by the `crc` crate's table (the portable path).
pub fn crc32c_table(bytes: &[u8]) -> u32 {
    CASTAGNOLI.checksum(bytes)
}

/// CRC-32C by the SSE4.2 `crc32` instruction: `crc = !0`, folded 8 bytes (then 1) at a time
/// with the reflected polynomial, `!crc` at the end.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.2")]
unsafe fn crc32c_sse42(bytes: &[u8]) -> u32 {
    use std::arch::x86_64::{_mm_crc32_u64, _mm_crc32_u8};
    let mut crc: u64 = 0xFFFF_FFFF;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let v = u64::from_le_bytes([w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]]);
        crc = _mm_crc32_u64(crc, v);
    }
    let mut crc = crc as u32;
    for &b in words.remainder() {
        crc = _mm_crc32_u8(crc, b);
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn check_value_of_the_standard_test_vector() {
        // The catalogue's check value: CRC-32C("123456789") = 0xE3069283.
        for f in [crc32c, crc32c_table] {
            assert_eq!(f(b"123456789"), 0xE306_9283);
            assert_eq!(f(b""), 0);
            // RFC 3720 (iSCSI) B.4: 32 bytes of zeros.
            assert_eq!(f(&[0u8; 32]), 0x8A91_36AA);
        }
    }

    #[test]
    fn hardware_and_table_paths_agree() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for n in 0..600 {
            let data: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            assert_eq!(crc32c(&data), crc32c_table(&data), "length {n}");
        }
    }
}

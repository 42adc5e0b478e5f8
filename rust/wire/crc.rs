//! CRC-32C (Castagnoli, polynomial 0x1EDC6F41 reflected, init and final xor 0xFFFFFFFF), the
//! checksum that ends every frame. The `crc` crate's slice-by-16 table keeps it well above a
//! gigabyte per second without target-specific instructions.

use ::crc::{Crc, Table, CRC_32_ISCSI};

const CASTAGNOLI: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISCSI);

/// CRC-32C of `bytes`.
#[inline]
pub fn crc32c(bytes: &[u8]) -> u32 {
    CASTAGNOLI.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_of_the_standard_test_vector() {
        // The catalogue's check value: CRC-32C("123456789") = 0xE3069283.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
        // RFC 3720 (iSCSI) B.4: 32 bytes of zeros.
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
    }
}

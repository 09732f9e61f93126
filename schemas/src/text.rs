//! Fixed-capacity UTF-8 text fields (NUL padded), used for names and refusal messages.

/// Copies `text` into `field`, truncated at a character boundary, NUL padded.
pub fn encode_text<const N: usize>(text: &str) -> [u8; N] {
    let mut field = [0u8; N];
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
    field
}

/// Reads a NUL-padded text field; invalid UTF-8 is replaced rather than rejected.
pub fn decode_text(field: &[u8]) -> String {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_truncates_on_char_boundary() {
        let field: [u8; 8] = encode_text("python");
        assert_eq!(decode_text(&field), "python");
        let field: [u8; 4] = encode_text("aé€");
        assert_eq!(decode_text(&field), "aé");
    }
}

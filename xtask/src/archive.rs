//! The symbol index of a GNU `ar` archive (its `/` member): the global symbols a static library
//! defines, read without binutils.
//!
//! Layout: `!<arch>\n`, then members, each a 60-byte header (name 16, date 12, uid 6, gid 6,
//! mode 8, size 10, "`\n") and its data padded to an even length. The first member, named `/`,
//! is the index: a big-endian 32-bit count `n`, `n` big-endian member offsets, then `n`
//! NUL-terminated symbol names.

use std::collections::BTreeSet;

const MAGIC: &[u8] = b"!<arch>\n";
const HEADER: usize = 60;

/// The names in the archive's symbol index.
pub fn defined_symbols(data: &[u8]) -> Result<BTreeSet<String>, String> {
    if !data.starts_with(MAGIC) {
        return Err("not an ar archive".into());
    }
    let mut at = MAGIC.len();
    while at + HEADER <= data.len() {
        let h = &data[at..at + HEADER];
        if &h[58..60] != b"`\n" {
            return Err(format!("bad member header at {at}"));
        }
        let name = std::str::from_utf8(&h[..16])
            .map_err(|e| e.to_string())?
            .trim_end();
        let size: usize = std::str::from_utf8(&h[48..58])
            .map_err(|e| e.to_string())?
            .trim()
            .parse()
            .map_err(|e| format!("member size at {at}: {e}"))?;
        let body = data
            .get(at + HEADER..at + HEADER + size)
            .ok_or_else(|| format!("member at {at} truncated"))?;
        if name == "/" {
            return index_names(body);
        }
        at += HEADER + size + (size & 1);
    }
    Err("no symbol index (run ranlib on the archive)".into())
}

fn index_names(body: &[u8]) -> Result<BTreeSet<String>, String> {
    let word = |i: usize| {
        body.get(i..i + 4)
            .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize)
            .ok_or("symbol index truncated")
    };
    let n = word(0)?;
    let names = body.get(4 + 4 * n..).ok_or("symbol index truncated")?;
    let set: BTreeSet<String> = names
        .split(|&b| b == 0)
        .filter(|s| !s.is_empty())
        .take(n)
        .map(|s| String::from_utf8_lossy(s).into_owned())
        .collect();
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn member(name: &str, body: &[u8]) -> Vec<u8> {
        let mut h = format!(
            "{name:<16}{:<12}{:<6}{:<6}{:<8}{:<10}`\n",
            0,
            0,
            0,
            644,
            body.len()
        )
        .into_bytes();
        assert_eq!(h.len(), HEADER);
        h.extend_from_slice(body);
        if body.len() % 2 == 1 {
            h.push(b'\n');
        }
        h
    }

    /// An archive with an index naming memcpy, memset and __aeabi_memclr, and one object.
    fn archive(first: Option<Vec<u8>>) -> Vec<u8> {
        let mut idx = 3u32.to_be_bytes().to_vec();
        for off in [100u32, 100, 200] {
            idx.extend_from_slice(&off.to_be_bytes());
        }
        idx.extend_from_slice(b"memcpy\0memset\0__aeabi_memclr\0");
        let mut a = MAGIC.to_vec();
        if let Some(f) = first {
            a.extend(f);
        }
        a.extend(member("/", &idx));
        a.extend(member("lib_a-memcpy.o/", b"\x7fELF..."));
        a
    }

    #[test]
    fn reads_the_index() {
        let s = defined_symbols(&archive(None)).unwrap();
        let want: BTreeSet<String> = ["memcpy", "memset", "__aeabi_memclr"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(s, want);
        // Members before the index (odd length, padded) are skipped.
        let s = defined_symbols(&archive(Some(member("x.o/", b"abc")))).unwrap();
        assert_eq!(s.len(), 3);
    }

    #[test]
    fn rejects_what_is_not_an_indexed_archive() {
        assert!(defined_symbols(b"\x7fELF").is_err());
        let mut no_index = MAGIC.to_vec();
        no_index.extend(member("a.o/", b"xy"));
        assert!(defined_symbols(&no_index).is_err());
        let mut bad = archive(None);
        bad[MAGIC.len() + 58] = b'x';
        assert!(defined_symbols(&bad).is_err());
        let a = archive(None);
        assert!(
            defined_symbols(&a[..MAGIC.len() + HEADER + 6]).is_err(),
            "truncated"
        );
    }
}

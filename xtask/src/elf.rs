//! Just enough of ELF32 (little-endian) to size a firmware image: section headers and the symbol
//! table. No binutils needed (arm-none-eabi-size may not exist on the machine).

use std::collections::BTreeMap;

/// A section: name, type, flags, address, size.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Section {
    /// Name (`.text`, ...).
    pub name: String,
    /// `sh_type` (1 PROGBITS, 8 NOBITS, ...).
    pub kind: u32,
    /// `sh_flags` (2 = ALLOC).
    pub flags: u32,
    /// Load address.
    pub addr: u32,
    /// Size in bytes.
    pub size: u32,
}

const SHT_SYMTAB: u32 = 2;
const SHT_NOBITS: u32 = 8;
const SHF_ALLOC: u32 = 2;
const SHF_WRITE: u32 = 1;

/// A parsed image.
#[derive(Clone, Debug, Default)]
pub struct Elf {
    /// Every section.
    pub sections: Vec<Section>,
    /// Defined symbols by name: (value, size).
    pub symbols: BTreeMap<String, (u32, u32)>,
    /// Defined symbols with global or weak binding (what a link can resolve against).
    pub globals: std::collections::BTreeSet<String>,
    /// Undefined symbols (what the file needs from elsewhere).
    pub undefined: std::collections::BTreeSet<String>,
    /// Defined symbols of type function.
    pub functions: std::collections::BTreeSet<String>,
}

fn u16le(d: &[u8], o: usize) -> Result<u16, String> {
    d.get(o..o + 2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .ok_or_else(|| format!("ELF truncated at {o}"))
}

fn u32le(d: &[u8], o: usize) -> Result<u32, String> {
    d.get(o..o + 4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .ok_or_else(|| format!("ELF truncated at {o}"))
}

fn cstr(d: &[u8], o: usize) -> String {
    let tail = d.get(o..).unwrap_or(&[]);
    let end = tail.iter().position(|&b| b == 0).unwrap_or(tail.len());
    String::from_utf8_lossy(&tail[..end]).into_owned()
}

impl Elf {
    /// Parses a 32-bit little-endian ELF file's bytes.
    pub fn parse(d: &[u8]) -> Result<Self, String> {
        if d.len() < 52 || &d[..4] != b"\x7fELF" {
            return Err("not an ELF file".into());
        }
        if d[4] != 1 || d[5] != 1 {
            return Err("not a 32-bit little-endian ELF file".into());
        }
        let shoff = u32le(d, 0x20)? as usize;
        let shentsize = u16le(d, 0x2e)? as usize;
        let shnum = u16le(d, 0x30)? as usize;
        let shstrndx = u16le(d, 0x32)? as usize;
        let hdr = |i: usize, f: usize| u32le(d, shoff + i * shentsize + f);
        let mut raw = Vec::with_capacity(shnum);
        for i in 0..shnum {
            // name, type, flags, addr, offset, size, link, info, addralign, entsize
            let mut h = [0u32; 10];
            for (k, v) in h.iter_mut().enumerate() {
                *v = hdr(i, 4 * k)?;
            }
            raw.push(h);
        }
        let strtab = raw.get(shstrndx).ok_or("bad section-name table index")?[4] as usize;
        let sections: Vec<Section> = raw
            .iter()
            .map(|h| Section {
                name: cstr(d, strtab + h[0] as usize),
                kind: h[1],
                flags: h[2],
                addr: h[3],
                size: h[5],
            })
            .collect();
        let mut symbols = BTreeMap::new();
        let mut globals = std::collections::BTreeSet::new();
        let mut undefined = std::collections::BTreeSet::new();
        let mut functions = std::collections::BTreeSet::new();
        for h in raw.iter().filter(|h| h[1] == SHT_SYMTAB) {
            let (off, size, link, ent) = (h[4] as usize, h[5] as usize, h[6] as usize, h[9]);
            let ent = if ent == 0 { 16 } else { ent as usize };
            let names = raw.get(link).ok_or("bad symbol string table")?[4] as usize;
            for k in 0..size / ent {
                let o = off + k * ent;
                let name = cstr(d, names + u32le(d, o)? as usize);
                let value = u32le(d, o + 4)?;
                let sz = u32le(d, o + 8)?;
                let info = d.get(o + 12).copied().unwrap_or(0);
                let bind = info >> 4;
                let shndx = u16le(d, o + 14)?;
                if name.is_empty() {
                    continue;
                }
                if shndx == 0 {
                    undefined.insert(name);
                    continue;
                }
                if bind == 1 || bind == 2 {
                    globals.insert(name.clone());
                }
                if info & 0xf == 2 {
                    functions.insert(name.clone());
                }
                symbols.insert(name, (value, sz));
            }
        }
        Ok(Self {
            sections,
            symbols,
            globals,
            undefined,
            functions,
        })
    }

    /// Bytes stored in flash: every allocated section with contents (code, read-only data, the
    /// vector table, unwind tables and the initial values of `.data`).
    pub fn flash_bytes(&self) -> u64 {
        self.sections
            .iter()
            .filter(|s| s.flags & SHF_ALLOC != 0 && s.kind != SHT_NOBITS)
            .map(|s| s.size as u64)
            .sum()
    }

    /// Bytes of static RAM: writable allocated sections (`.data` and `.bss`).
    pub fn ram_bytes(&self) -> u64 {
        self.sections
            .iter()
            .filter(|s| s.flags & SHF_ALLOC != 0 && s.flags & SHF_WRITE != 0)
            .map(|s| s.size as u64)
            .sum()
    }

    /// Size of a named section (0 if absent).
    pub fn section_size(&self, name: &str) -> u64 {
        self.sections
            .iter()
            .filter(|s| s.name == name)
            .map(|s| s.size as u64)
            .sum()
    }

    /// Size of a defined symbol.
    pub fn symbol_size(&self, name: &str) -> Option<u64> {
        self.symbols.get(name).map(|&(_, s)| s as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made ELF32 with a null section, .text (PROGBITS, ALLOC|EXEC, 100 bytes), .bss
    /// (NOBITS, ALLOC|WRITE, 64 bytes), .symtab with one symbol and the two string tables.
    fn tiny_elf() -> Vec<u8> {
        let shstr = b"\0.text\0.bss\0.symtab\0.strtab\0.shstrtab\0".to_vec();
        let strtab = b"\0BUF\0memcpy\0".to_vec();
        let mut sym = vec![0u8; 16]; // null symbol
        let mut s1 = Vec::new();
        s1.extend_from_slice(&1u32.to_le_bytes()); // name "BUF"
        s1.extend_from_slice(&0x2000_0000u32.to_le_bytes());
        s1.extend_from_slice(&64u32.to_le_bytes());
        s1.extend_from_slice(&[0x11, 0]); // info, other
        s1.extend_from_slice(&2u16.to_le_bytes()); // section .bss
        sym.extend_from_slice(&s1);
        let mut s2 = Vec::new();
        s2.extend_from_slice(&5u32.to_le_bytes()); // name "memcpy"
        s2.extend_from_slice(&[0; 8]);
        s2.extend_from_slice(&[0x12, 0]); // global function
        s2.extend_from_slice(&0u16.to_le_bytes()); // undefined
        sym.extend_from_slice(&s2);
        let mut d = vec![0u8; 52];
        d[..4].copy_from_slice(b"\x7fELF");
        d[4] = 1;
        d[5] = 1;
        let off_shstr = d.len();
        d.extend_from_slice(&shstr);
        let off_str = d.len();
        d.extend_from_slice(&strtab);
        let off_sym = d.len();
        d.extend_from_slice(&sym);
        while !d.len().is_multiple_of(4) {
            d.push(0);
        }
        let shoff = d.len();
        let sh = |name: u32,
                  kind: u32,
                  flags: u32,
                  addr: u32,
                  off: usize,
                  size: usize,
                  link: u32,
                  ent: u32| {
            let mut h = Vec::new();
            for v in [
                name,
                kind,
                flags,
                addr,
                off as u32,
                size as u32,
                link,
                0,
                4,
                ent,
            ] {
                h.extend_from_slice(&v.to_le_bytes());
            }
            h
        };
        d.extend(sh(0, 0, 0, 0, 0, 0, 0, 0));
        d.extend(sh(1, 1, 6, 0x0800_0000, 0, 100, 0, 0));
        d.extend(sh(7, 8, 3, 0x2000_0000, 0, 64, 0, 0));
        d.extend(sh(12, 2, 0, 0, off_sym, sym.len(), 4, 16));
        d.extend(sh(20, 3, 0, 0, off_str, strtab.len(), 0, 0));
        d.extend(sh(28, 3, 0, 0, off_shstr, shstr.len(), 0, 0));
        d[0x20..0x24].copy_from_slice(&(shoff as u32).to_le_bytes());
        d[0x2e..0x30].copy_from_slice(&40u16.to_le_bytes());
        d[0x30..0x32].copy_from_slice(&6u16.to_le_bytes());
        d[0x32..0x34].copy_from_slice(&5u16.to_le_bytes());
        d
    }

    #[test]
    fn sizes_sections_and_symbols() {
        let e = Elf::parse(&tiny_elf()).unwrap();
        assert_eq!(e.section_size(".text"), 100);
        assert_eq!(e.flash_bytes(), 100);
        assert_eq!(e.ram_bytes(), 64);
        assert_eq!(e.symbol_size("BUF"), Some(64));
        assert_eq!(e.symbol_size("NOPE"), None);
        assert!(e.globals.contains("BUF"));
        assert!(e.undefined.contains("memcpy") && !e.globals.contains("memcpy"));
        assert!(e.functions.is_empty(), "BUF is an object");
        assert_eq!(e.symbol_size("memcpy"), None);
    }

    #[test]
    fn rejects_garbage() {
        assert!(
            Elf::parse(b"not an elf at all, certainly not one with 52 bytes of header").is_err()
        );
        let mut e = tiny_elf();
        e[4] = 2;
        assert!(Elf::parse(&e).is_err());
    }
}

//! Worst-case stack depth of a task from the linked image's call graph.
//!
//! - Frames: for C functions GCC's `-fstack-usage` figure (`.su` files); for every function
//!   (the Rust object's included) the bytes its code moves the stack pointer down, read from
//!   `arm-none-eabi-objdump -d`: `push`, `stmdb sp!`, `vpush` / `vstmdb sp!`, `sub sp, #n`,
//!   `str rX, [sp, #-n]!`, all summed (an upper bound when a function pushes on several paths).
//!   A `sub sp, rN` (a frame of run-time size) is reported.
//! - Calls: `bl` / `blx` to a symbol, and branches to the start of another function (tail calls,
//!   counted as calls: an upper bound). Indirect calls (`blx rN`, `bx rN`) may reach any function
//!   whose address the reachable code loads from its literal pools; sites whose targets come
//!   from elsewhere (a table in memory) are not seen and are listed.
//! - The worst path is the deepest one from the task's entry function; a function already on the
//!   path is not entered again (recursion is reported, not followed).

use std::collections::{BTreeMap, BTreeSet};

/// A function of the disassembly.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Function {
    /// Start address (even).
    pub addr: u32,
    /// Bytes the code moves the stack pointer down.
    pub frame: u32,
    /// Functions it calls or branches to.
    pub calls: BTreeSet<String>,
    /// Indirect call sites.
    pub indirect: u32,
    /// Whether it moves the stack pointer by a register.
    pub dynamic: bool,
    /// Functions whose address it loads from its literal pool.
    pub fn_ptrs: BTreeSet<String>,
}

fn register_count(list: &str) -> u32 {
    list.trim()
        .trim_start_matches('{')
        .trim_end_matches('}')
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| match p.split_once('-') {
            Some((a, b)) => {
                let n = |r: &str| {
                    r.trim_start_matches(|c: char| c.is_ascii_alphabetic())
                        .parse::<u32>()
                        .unwrap_or(0)
                };
                n(b).saturating_sub(n(a)) + 1
            }
            None => 1,
        })
        .sum()
}

fn immediate(op: &str) -> Option<u32> {
    let i = op.find('#')?;
    let t: String = op[i + 1..]
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric())
        .collect();
    match t.strip_prefix("0x") {
        Some(h) => u32::from_str_radix(h, 16).ok(),
        None => t.parse().ok(),
    }
}

/// `ADDR <name>` of a branch operand, when the target is a symbol's start (no `+offset`).
fn branch_target(op: &str) -> Option<&str> {
    let s = op.find('<')?;
    let e = op.rfind('>')?;
    let name = &op[s + 1..e];
    (!name.contains('+')).then_some(name)
}

const CONDITIONS: [&str; 17] = [
    "", "eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt",
    "le",
];

/// Parses `arm-none-eabi-objdump -d --no-show-raw-insn` output. A literal-pool word counts as a
/// function pointer when it is the Thumb address of a symbol `is_function` accepts (the ELF
/// symbol table's function symbols; data in the code section has symbols too).
pub fn parse_objdump(text: &str, is_function: &dyn Fn(&str) -> bool) -> BTreeMap<String, Function> {
    let mut funcs: BTreeMap<String, Function> = BTreeMap::new();
    let mut words: Vec<(String, u32)> = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        if let Some(h) = line.strip_suffix(">:")
            && let Some((addr, name)) = h.split_once(" <")
            && let Ok(a) = u32::from_str_radix(addr.trim(), 16)
        {
            cur = Some(name.to_string());
            funcs.insert(
                name.to_string(),
                Function {
                    addr: a,
                    ..Function::default()
                },
            );
            continue;
        }
        let Some(name) = &cur else { continue };
        let Some((_, rest)) = line.split_once(":\t") else {
            continue;
        };
        let (mn, op) = rest.split_once('\t').unwrap_or((rest, ""));
        let op = op.split(" @ ").next().unwrap_or(op).trim();
        let f = funcs.get_mut(name).expect("current function");
        // The mnemonic without its width suffix (push.w, b.n); directives (.word) stay whole.
        let base = match mn.strip_prefix('.') {
            Some(_) => mn,
            None => mn.split('.').next().unwrap_or(mn),
        };
        match base {
            "push" => f.frame += 4 * register_count(op),
            "stmdb" | "stmfd" if op.starts_with("sp!") => {
                f.frame += 4 * register_count(op.split_once(',').map_or("", |x| x.1))
            }
            "vpush" => f.frame += vector_bytes(op),
            "vstmdb" if op.starts_with("sp!") => {
                f.frame += vector_bytes(op.split_once(',').map_or("", |x| x.1))
            }
            "sub" | "subw" if op.starts_with("sp, ") => {
                // sub sp, #n / sub sp, sp, #n allocate; sub sp, rN allocates a run-time size;
                // sub sp, rN, #n restores sp from a frame pointer.
                let src = op.trim_start_matches("sp, ");
                if src.starts_with('#') {
                    f.frame += immediate(src).unwrap_or(0);
                } else if !src.contains(',') {
                    f.dynamic = true;
                }
            }
            "str" => {
                if let Some(n) = op
                    .split("[sp, #-")
                    .nth(1)
                    .and_then(|x| x.strip_suffix("]!"))
                {
                    f.frame += n.parse::<u32>().unwrap_or(0);
                }
            }
            "bl" | "blx" if op.starts_with(|c: char| c.is_ascii_hexdigit()) => {
                if let Some(t) = branch_target(op) {
                    f.calls.insert(t.to_string());
                }
            }
            "blx" => f.indirect += 1,
            "bx" if op != "lr" => f.indirect += 1,
            ".word" => {
                if let Some(v) = op
                    .split_whitespace()
                    .next()
                    .and_then(|w| u32::from_str_radix(w.trim_start_matches("0x"), 16).ok())
                    && v & 1 == 1
                {
                    words.push((name.clone(), v & !1));
                }
            }
            b if b.strip_prefix('b').is_some_and(|c| CONDITIONS.contains(&c)) => {
                if let Some(t) = branch_target(op)
                    && t != name
                {
                    f.calls.insert(t.to_string());
                }
            }
            _ => {}
        }
    }
    let by_addr: BTreeMap<u32, String> = funcs.iter().map(|(n, f)| (f.addr, n.clone())).collect();
    for (owner, v) in words {
        if let Some(target) = by_addr.get(&v).filter(|t| is_function(t))
            && let Some(f) = funcs.get_mut(&owner)
        {
            f.fn_ptrs.insert(target.clone());
        }
    }
    funcs
}

fn vector_bytes(op: &str) -> u32 {
    let per = if op.trim_start_matches('{').starts_with('d') {
        8
    } else {
        4
    };
    per * register_count(op)
}

/// The deepest path of a task.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Path {
    /// Sum of the frames on it.
    pub bytes: u32,
    /// The functions from the entry down, with the frame counted for each.
    pub frames: Vec<(String, u32)>,
}

/// What the call graph of a task holds besides its deepest path.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Graph {
    /// Functions reachable from the entry.
    pub reachable: BTreeSet<String>,
    /// Targets assumed for indirect calls (addresses loaded by reachable code).
    pub indirect_targets: BTreeSet<String>,
    /// Reachable functions with indirect call sites.
    pub indirect_callers: BTreeSet<String>,
    /// Reachable functions with a frame of run-time size.
    pub dynamic: BTreeSet<String>,
    /// Functions met again on a path (recursion, not followed).
    pub recursion: BTreeSet<String>,
    /// Called names that are not functions of the disassembly.
    pub unknown: BTreeSet<String>,
}

/// The worst path from `entry`, not descending into `stop` (their frames count, their callees
/// do not), with frames from `frame_of` (C functions' `-fstack-usage` figures) where it has one.
pub fn worst_path(
    funcs: &BTreeMap<String, Function>,
    entry: &str,
    stop: &BTreeSet<String>,
    frame_of: &dyn Fn(&str, &Function) -> u32,
) -> Option<(Path, Graph)> {
    worst_path_with(funcs, entry, stop, frame_of, &[])
}

/// [`worst_path`] with calls the disassembly cannot show added (`(caller, callee)`: a call
/// through a table in RAM).
pub fn worst_path_with(
    funcs: &BTreeMap<String, Function>,
    entry: &str,
    stop: &BTreeSet<String>,
    frame_of: &dyn Fn(&str, &Function) -> u32,
    extra: &[(&str, &str)],
) -> Option<(Path, Graph)> {
    funcs.get(entry)?;
    let mut funcs = funcs.clone();
    for (caller, callee) in extra {
        if let Some(f) = funcs.get_mut(*caller) {
            f.calls.insert(callee.to_string());
        }
    }
    let funcs = &funcs;
    let mut g = Graph::default();
    // Reachable set and the indirect targets, to a fixed point.
    let mut todo = vec![entry.to_string()];
    while let Some(n) = todo.pop() {
        let Some(f) = funcs.get(&n) else {
            g.unknown.insert(n);
            continue;
        };
        if !g.reachable.insert(n.clone()) {
            continue;
        }
        if f.dynamic {
            g.dynamic.insert(n.clone());
        }
        if stop.contains(&n) {
            continue;
        }
        for t in &f.fn_ptrs {
            if g.indirect_targets.insert(t.clone()) {
                // Already reached callers with indirect sites may now reach t.
                if !g.indirect_callers.is_empty() {
                    todo.push(t.clone());
                }
            }
        }
        if f.indirect > 0 {
            g.indirect_callers.insert(n.clone());
            todo.extend(g.indirect_targets.iter().cloned());
        }
        todo.extend(f.calls.iter().cloned());
    }
    let mut memo: BTreeMap<String, Path> = BTreeMap::new();
    let mut on_path: Vec<String> = Vec::new();
    let p = deepest(
        funcs,
        entry,
        stop,
        frame_of,
        &mut g,
        &mut memo,
        &mut on_path,
    );
    Some((p, g))
}

fn deepest(
    funcs: &BTreeMap<String, Function>,
    n: &str,
    stop: &BTreeSet<String>,
    frame_of: &dyn Fn(&str, &Function) -> u32,
    g: &mut Graph,
    memo: &mut BTreeMap<String, Path>,
    on_path: &mut Vec<String>,
) -> Path {
    if let Some(p) = memo.get(n) {
        return p.clone();
    }
    let Some(f) = funcs.get(n) else {
        return Path::default();
    };
    let frame = frame_of(n, f);
    let mut best = Path::default();
    if !stop.contains(n) {
        on_path.push(n.to_string());
        let mut callees: BTreeSet<String> = f.calls.clone();
        if f.indirect > 0 {
            callees.extend(g.indirect_targets.iter().cloned());
        }
        for c in &callees {
            if on_path.iter().any(|p| p == c) {
                g.recursion.insert(c.clone());
                continue;
            }
            let p = deepest(funcs, c, stop, frame_of, g, memo, on_path);
            if p.bytes > best.bytes {
                best = p;
            }
        }
        on_path.pop();
    }
    let mut frames = vec![(n.to_string(), frame)];
    frames.extend(best.frames);
    let p = Path {
        bytes: frame + best.bytes,
        frames,
    };
    memo.insert(n.to_string(), p.clone());
    p
}

/// A readable name for Rust's legacy mangling (`_ZN` length-prefixed segments, hash dropped);
/// other names as they are.
pub fn short_name(name: &str) -> String {
    let Some(mut rest) = name.strip_prefix("_ZN") else {
        return name.to_string();
    };
    let mut parts = Vec::new();
    while let Some(len_end) = rest.find(|c: char| !c.is_ascii_digit()) {
        let Ok(len) = rest[..len_end].parse::<usize>() else {
            break;
        };
        let Some(seg) = rest.get(len_end..len_end + len) else {
            break;
        };
        rest = &rest[len_end + len..];
        let is_hash = seg.len() == 17 && seg.starts_with('h');
        if !is_hash {
            // A segment starting with an escape carries a leading underscore (`_$LT$`).
            let seg = seg
                .strip_prefix("_$")
                .map_or(seg.to_string(), |r| format!("${r}"));
            parts.push(
                seg.replace("$LT$", "<")
                    .replace("$GT$", ">")
                    .replace("$C$", ",")
                    .replace("$u20$", " ")
                    .replace("$RF$", "&")
                    .replace("..", "::"),
            );
        }
    }
    if parts.is_empty() {
        name.to_string()
    } else {
        parts.join("::")
    }
}

/// GCC `-fstack-usage` lines: `file:line:col:function<TAB>bytes<TAB>static|dynamic[,bounded]`.
/// The largest figure per function name, and whether any of them is not static.
pub fn parse_su(text: &str) -> BTreeMap<String, (u32, bool)> {
    let mut m: BTreeMap<String, (u32, bool)> = BTreeMap::new();
    for l in text.lines() {
        let mut it = l.split('\t');
        let (Some(loc), Some(bytes), Some(kind)) = (it.next(), it.next(), it.next()) else {
            continue;
        };
        let Some(name) = loc.rsplit(':').next() else {
            continue;
        };
        let Ok(b) = bytes.trim().parse::<u32>() else {
            continue;
        };
        let e = m.entry(name.to_string()).or_insert((0, false));
        e.0 = e.0.max(b);
        e.1 |= kind.trim() != "static";
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    const DIS: &str = "
cf2.elf:     file format elf32-littlearm

Disassembly of section .text:

08000100 <task>:
 8000100:\tpush\t{r3, lr}
 8000102:\tbl\t8000200 <work>
 8000106:\tbl\t8000300 <log>
 800010a:\tb.n\t8000102 <task+0x2>

08000200 <work>:
 8000200:\tpush\t{r4, r5, r6, r7, lr}
 8000202:\tstmdb\tsp!, {r8, r9, sl, fp}
 8000206:\tsub\tsp, #4
 8000208:\tvpush\t{d8-d15}
 800020c:\tsub.w\tsp, sp, #1024\t@ 0x400
 8000210:\tbl\t8000400 <leaf>
 8000214:\tbeq.w\t8000500 <tail>
 8000218:\tadd.w\tsp, sp, #1024\t@ 0x400
 800021c:\tpop\t{r4, r5, r6, r7, pc}

08000300 <log>:
 8000300:\tstr.w\tlr, [sp, #-4]!
 8000304:\tsub\tsp, #20
 8000306:\tldr\tr3, [pc, #8]\t@ (8000310 <log+0x10>)
 8000308:\tblx\tr3
 800030a:\tbl\t8000100 <task>
 800030e:\tpop\t{pc}
 8000310:\t.word\t0x08000601

08000400 <leaf>:
 8000400:\tbx\tlr

08000500 <tail>:
 8000500:\tsub\tsp, r2
 8000502:\tbx\tlr

08000600 <putc>:
 8000600:\tpush\t{r4, lr}
 8000602:\tsub\tsp, #56\t@ 0x38
 8000604:\tpop\t{r4, pc}

08000700 <table>:
 8000700:\t.word\t0x08000701
";

    fn not_table(n: &str) -> bool {
        n != "table"
    }

    fn disassembly_frame(_: &str, f: &Function) -> u32 {
        f.frame
    }

    #[test]
    fn frames_calls_and_literal_function_pointers() {
        let f = parse_objdump(DIS, &not_table);
        assert_eq!(f.len(), 7);
        assert!(f["table"].fn_ptrs.is_empty(), "data is no function pointer");
        assert_eq!(f["task"].frame, 8);
        // 5 + 4 registers, 4, 8 double registers, 1024.
        assert_eq!(f["work"].frame, 20 + 16 + 4 + 64 + 1024);
        assert_eq!(f["log"].frame, 4 + 20);
        assert_eq!(f["putc"].frame, 8 + 56);
        let calls = |n: &str| f[n].calls.iter().cloned().collect::<Vec<_>>();
        assert_eq!(
            calls("task"),
            ["log", "work"],
            "the loop branch is not a call"
        );
        assert_eq!(
            calls("work"),
            ["leaf", "tail"],
            "a conditional tail call counts"
        );
        assert_eq!(
            (f["log"].indirect, f["leaf"].indirect),
            (1, 0),
            "bx lr is a return"
        );
        assert!(f["tail"].dynamic);
        assert_eq!(f["log"].fn_ptrs.iter().collect::<Vec<_>>(), ["putc"]);
        assert_eq!(f["work"].addr, 0x0800_0200);
    }

    #[test]
    fn the_worst_path_follows_indirect_calls_and_cuts_recursion() {
        let f = parse_objdump(DIS, &not_table);
        let (p, g) = worst_path(&f, "task", &BTreeSet::new(), &disassembly_frame).unwrap();
        // task 8 + work 1128 + (leaf 0 | tail 0) beats task 8 + log 24 + putc 64.
        assert_eq!(p.bytes, 8 + 1128);
        assert_eq!(p.frames[..2], [("task".into(), 8), ("work".into(), 1128)]);
        assert_eq!(g.indirect_targets.iter().collect::<Vec<_>>(), ["putc"]);
        assert!(g.reachable.contains("putc"));
        assert_eq!(g.recursion.iter().collect::<Vec<_>>(), ["task"]);
        assert_eq!(g.dynamic.iter().collect::<Vec<_>>(), ["tail"]);
        // Without work's subtree, the console path is the deepest: task, log, putc.
        let stop: BTreeSet<String> = ["work".to_string()].into();
        let (p, _) = worst_path(&f, "task", &stop, &disassembly_frame).unwrap();
        assert_eq!(p.bytes, 1136, "work's own frame still counts");
        let stop: BTreeSet<String> = ["work".to_string(), "leaf".to_string()].into();
        let big = |n: &str, fr: &Function| if n == "putc" { 2000 } else { fr.frame };
        let (p, _) = worst_path(&f, "task", &stop, &big).unwrap();
        assert_eq!(p.bytes, 8 + 24 + 2000, "the frame source is used");
        assert!(worst_path(&f, "nope", &stop, &big).is_none());
        // A call through a table in RAM, added by hand: leaf now reaches putc.
        let (p, _) = worst_path_with(
            &f,
            "task",
            &BTreeSet::new(),
            &disassembly_frame,
            &[("leaf", "putc")],
        )
        .unwrap();
        assert_eq!(p.bytes, 8 + 1128 + 64);
    }

    #[test]
    fn rust_names_made_readable() {
        assert_eq!(
            short_name(
                "_ZN11nanompc_ocp3rti42RtiSolver$LT$T$C$M$C$I$C$B$C$_$C$_$C$C$GT$7prepare17h0642391cfd5ca127E"
            ),
            "nanompc_ocp::rti::RtiSolver<T,M,I,B,_,_,C>::prepare"
        );
        assert_eq!(
            short_name(
                "_ZN106_$LT$nanompc_quad..rate_sens..RateErk$LT$T$GT$$u20$as$u20$nanompc_ocp..integrator..Integrator$LT$T$GT$$GT$13simulate_sens17h895bc7d17c5b7f07E"
            ),
            "<nanompc_quad::rate_sens::RateErk<T> as nanompc_ocp::integrator::Integrator<T>>::simulate_sens"
        );
        assert_eq!(short_name("appTask"), "appTask");
        assert_eq!(short_name("_ZNbad"), "_ZNbad");
    }

    #[test]
    fn stack_usage_files() {
        let su = "../src/modules/src/app_handler.c:51:13:appTask\t8\tstatic\n\
                  src/a.c:1:1:f\t16\tstatic\n\
                  src/b.c:9:1:f\t24\tstatic\n\
                  src/c.c:3:5:g\t32\tdynamic,bounded\n\
                  garbage line\n";
        let m = parse_su(su);
        assert_eq!(m["appTask"], (8, false));
        assert_eq!(m["f"], (24, false), "the larger of two statics of one name");
        assert_eq!(m["g"], (32, true));
        assert_eq!(m.len(), 3);
    }
}

//! The markdown report: a title, the caller's summary table, and the figures.

use crate::Figure;
use crate::error::PlotError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Escapes a table cell: pipes and line breaks would break the row.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// The path of `file` as a link from `dir`: relative when `file` lies under `dir` (or is
/// already relative), as given otherwise. Separators are `/`.
fn link(dir: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(dir).unwrap_or(file);
    let s = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/");
    // Markdown link targets may not hold spaces or parentheses unescaped.
    s.replace(' ', "%20")
        .replace('(', "%28")
        .replace(')', "%29")
}

/// Caption of a figure file: the known figure's title, or the file name.
fn caption(file: &Path) -> String {
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    Figure::ALL
        .iter()
        .find(|f| f.file_stem() == stem)
        .map(|f| f.title().to_string())
        .unwrap_or_else(|| {
            if stem == crate::ANIMATION_STEM {
                "3-D flight animation".to_string()
            } else {
                stem.replace('_', " ")
            }
        })
}

/// The report's markdown text (see [`write_report`]).
pub fn report_markdown(
    dir: &Path,
    title: &str,
    summary: &[(String, String)],
    files: &[PathBuf],
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", title.trim());
    if !summary.is_empty() {
        md.push_str("## Summary\n\n| quantity | value |\n| --- | --- |\n");
        for (k, v) in summary {
            let _ = writeln!(md, "| {} | {} |", cell(k), cell(v));
        }
        md.push('\n');
    }
    // Group files by stem: an image (PNG or GIF) shown inline, other formats linked beside it.
    let mut stems: Vec<(PathBuf, Vec<&PathBuf>)> = Vec::new();
    for f in files {
        let key = f.with_extension("");
        match stems.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(f),
            None => stems.push((key, vec![f])),
        }
    }
    if !stems.is_empty() {
        md.push_str("## Figures\n\n");
    }
    for (_, group) in &stems {
        let cap = caption(group[0]);
        let _ = writeln!(md, "### {cap}\n");
        let is_image = |f: &&&PathBuf| {
            matches!(
                f.extension().and_then(|e| e.to_str()),
                Some("png" | "gif" | "jpg" | "jpeg")
            )
        };
        if let Some(img) = group.iter().find(is_image) {
            let _ = writeln!(md, "![{cap}]({})\n", link(dir, img));
        }
        let links: Vec<String> = group
            .iter()
            .map(|f| {
                let ext = f
                    .extension()
                    .and_then(|e| e.to_str())
                    .unwrap_or("file")
                    .to_uppercase();
                format!("[{ext}]({})", link(dir, f))
            })
            .collect();
        let _ = writeln!(md, "Files: {}\n", links.join(" \u{b7} "));
    }
    md
}

/// Writes `dir/report.md`: a `# title`, the summary as a two-column table (rows given by the
/// caller, in order), and each figure with a relative link. Files with the same stem (e.g.
/// `position.svg` and `position.png`) are one entry: the PNG or GIF shown inline, every format
/// linked. Returns the report's path.
pub fn write_report(
    dir: &Path,
    title: &str,
    summary: &[(String, String)],
    files: &[PathBuf],
) -> Result<PathBuf, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join("report.md");
    std::fs::write(&path, report_markdown(dir, title, summary, files)).map_err(|source| {
        PlotError::Io {
            path: path.clone(),
            source,
        }
    })?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_has_table_and_relative_links() {
        let dir = Path::new("/tmp/out");
        let files = vec![
            dir.join("position.svg"),
            dir.join("position.png"),
            dir.join("flight.gif"),
        ];
        let md = report_markdown(
            dir,
            "helix",
            &[("RMS error (m)".into(), "0.01 | ok".into())],
            &files,
        );
        assert!(md.starts_with("# helix\n"));
        assert!(md.contains("| RMS error (m) | 0.01 \\| ok |"));
        assert!(md.contains("![Position vs reference](position.png)"));
        assert!(md.contains("[SVG](position.svg)"));
        assert!(md.contains("![3-D flight animation](flight.gif)"));
        assert!(!md.contains("/tmp/out"));
    }
}

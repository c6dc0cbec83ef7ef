//! Property tests of the TOML run configuration: any bytes give a resolved run or an error that
//! names the file and a line or a key; never a panic, an abort or a hang.

use nanompc::CliError;
use nanompc::config::{ConfigFile, Overrides, RunSpec};
use proptest::prelude::*;
use std::path::Path;

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let lines = bytes.split(|b| *b == b'\n').count();
    let resolved = ConfigFile::parse_bytes(bytes, Path::new("p.toml"))
        .and_then(|f| RunSpec::resolve(Some(&f), &Overrides::default()));
    match resolved {
        Ok(spec) => prop_assert!(spec.validate().is_ok()),
        Err(CliError::Config {
            file,
            line,
            column,
            key,
            message,
        }) => {
            prop_assert!(
                file.as_deref() == Some("p.toml") || key.is_some(),
                "{message}"
            );
            prop_assert!(line >= 1 || key.is_some(), "{message}");
            prop_assert!(
                line <= lines + 1 && (line == 0) == (column == 0),
                "{line}:{column}"
            );
            prop_assert!(!message.is_empty());
        }
        Err(e) => prop_assert!(false, "not a configuration error: {e}"),
    }
    Ok(())
}

/// A value: numbers of any size, strings, arrays, booleans, inline tables, junk.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => any::<f64>().prop_map(|v| format!("{v:?}")),
        2 => (-1000i64..1000).prop_map(|v| v.to_string()),
        1 => prop::sample::select(vec![
            "\"flat\"", "\"helix\"", "\"file\"", "\"rate\"", "true", "1e400", "-0.0", "nan",
            "[1, 2, 3]", "[]", "{ n = 0 }", "\"\u{e9}\"", "'", "[[", "inf", "0x10",
        ])
        .prop_map(String::from),
    ]
}

/// Lines of tables and keys of the configuration, and some that are not.
fn toml_text() -> impl Strategy<Value = String> {
    let table = prop::sample::select(vec![
        "[vehicle]",
        "[bounds]",
        "[horizon]",
        "[controller]",
        "[cost]",
        "[integrator]",
        "[solver]",
        "[scenario]",
        "[scenario.helix]",
        "[scenario.steps]",
        "[plant]",
        "[constraints]",
        "[obstacles]",
        "[nope]",
        "[[horizon]]",
    ])
    .prop_map(String::from);
    let key = prop::sample::select(vec![
        "preset",
        "name",
        "mass_kg",
        "n",
        "tf_s",
        "rate_hz",
        "reference",
        "w_stage",
        "stages",
        "steps",
        "qp_tol",
        "duration_s",
        "start",
        "radius_m",
        "moves",
        "kind",
        "substeps",
        "enabled",
        "z_min_m",
        "l1",
        "l2",
        "source",
        "path",
        "x",
    ]);
    let line = prop_oneof![
        1 => table,
        4 => (key, value()).prop_map(|(k, v)| format!("{k} = {v}")),
    ];
    prop::collection::vec(line, 0..12).prop_map(|l| l.join("\n"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        check(&bytes)?;
    }

    #[test]
    fn configuration_like_text(text in toml_text()) {
        check(text.as_bytes())?;
    }
}

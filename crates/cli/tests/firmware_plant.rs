//! The firmware plant's command lines without a checkout: each says how to get one, before any
//! work. (With a checkout, `crates/cfsil/tests/checkout.rs` flies it.)

mod common;
use common::err;

#[test]
fn the_firmware_plant_without_a_checkout_says_how_to_get_one() {
    // The environment of the test run may name a checkout; these calls name a folder that is
    // not one, which takes precedence.
    for args in [
        &[
            "sim",
            "hover",
            "--plant",
            "firmware",
            "--cf-firmware",
            "/nonexistent/fw",
        ][..],
        &[
            "compare",
            "hover",
            "--plant",
            "firmware",
            "--cf-firmware",
            "/nonexistent/fw",
        ],
        &[
            "sweep",
            "hover",
            "--runs",
            "2",
            "--plant",
            "firmware",
            "--cf-firmware",
            "/nonexistent/fw",
        ],
        &["firmware", "check", "--cf-firmware", "/nonexistent/fw"],
        &[
            "firmware",
            "fly",
            "hover",
            "--cf-firmware",
            "/nonexistent/fw",
        ],
    ] {
        let e = err(args);
        assert!(
            e.contains("/nonexistent/fw (from --cf-firmware) is not a crazyflie-firmware checkout"),
            "{args:?}: {e}"
        );
        assert!(e.contains("git clone --recursive"), "{args:?}: {e}");
    }
    let e = err(&[
        "firmware",
        "fly",
        "hover",
        "--controller",
        "indi",
        "--cf-firmware",
        "/x",
    ]);
    assert!(
        e.contains("--controller indi: one of all, nmpc, oot, pid, mellinger, brescianini, lee"),
        "{e}"
    );
    let e = err(&["compare", "hover", "--plant", "firmware", "--out", "/tmp/x"]);
    assert!(e.contains("--out"), "{e}");
}

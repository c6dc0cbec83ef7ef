//! Finding the user's crazyflie-firmware checkout and what it is.

use crate::Error;
use std::path::{Path, PathBuf};

/// The environment variable that names a checkout when no flag does.
pub const ENV: &str = "CRAZYFLIE_FIRMWARE";

/// How to get a checkout (printed when none is given or the one given is not usable).
pub const HOW_TO_GET: &str = "get a checkout with\n  \
git clone --recursive https://github.com/bitcraze/crazyflie-firmware\n  \
cd crazyflie-firmware && make cf2_defconfig\n\
then pass --cf-firmware DIR, set CRAZYFLIE_FIRMWARE=DIR, or set [firmware] dir = \"DIR\" in the \
config file";

/// Files a checkout must have: the sources nanompc compiles and the generated configuration.
const REQUIRED: &[&str] = &[
    "src/modules/interface/stabilizer_types.h",
    "src/modules/src/controller/controller_pid.c",
    "src/utils/src/pid.c",
    "src/modules/src/power_distribution_quadrotor.c",
    "vendor/CMSIS/CMSIS/DSP/Include/arm_math.h",
];

/// The generated Kconfig header (`make cf2_defconfig` writes it).
pub const AUTOCONF: &str = "build/include/generated/autoconf.h";

/// A usable checkout.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FirmwareTree {
    /// Its root.
    pub dir: PathBuf,
    /// `git rev-parse HEAD`, if it is a git work tree.
    pub commit: Option<String>,
    /// Whether `git status` shows changes to the firmware's own tracked files (the vendor
    /// submodules are not looked at).
    pub modified: bool,
}

impl FirmwareTree {
    /// The checkout from, in order: `flag`, the environment variable [`ENV`], `config`.
    /// Without any, [`Error::NoCheckout`].
    pub fn locate(flag: Option<&Path>, config: Option<&Path>) -> Result<Self, Error> {
        let env = std::env::var_os(ENV)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from);
        let (dir, from) = match (flag, env, config) {
            (Some(d), _, _) => (d.to_path_buf(), "--cf-firmware"),
            (None, Some(d), _) => (d, ENV),
            (None, None, Some(d)) => (d.to_path_buf(), "the config file's [firmware] dir"),
            (None, None, None) => return Err(Error::NoCheckout),
        };
        Self::open(&dir).map_err(|e| match e {
            Error::NotACheckout { dir, missing, .. } => Error::NotACheckout {
                dir,
                missing,
                from: from.to_string(),
            },
            e => e,
        })
    }

    /// The checkout at `dir`.
    pub fn open(dir: &Path) -> Result<Self, Error> {
        for f in REQUIRED {
            if !dir.join(f).is_file() {
                return Err(Error::NotACheckout {
                    dir: dir.to_path_buf(),
                    missing: f.to_string(),
                    from: "the path".into(),
                });
            }
        }
        if !dir.join(AUTOCONF).is_file() {
            return Err(Error::NotConfigured {
                dir: dir.to_path_buf(),
            });
        }
        let (commit, modified) = git_state(dir);
        Ok(Self {
            dir: dir.to_path_buf(),
            commit,
            modified,
        })
    }

    /// The commit as printed in reports: 12 hex digits, `+modified` when the tree has changes,
    /// `unknown` outside git.
    pub fn commit_label(&self) -> String {
        match &self.commit {
            Some(c) => format!(
                "{}{}",
                &c[..12.min(c.len())],
                if self.modified { "+modified" } else { "" }
            ),
            None => "unknown".into(),
        }
    }
}

/// The commit of the git work tree at `dir` (40 hex digits; None outside git) and whether the
/// firmware's own tracked files have changes (the vendor submodules are not looked at).
pub fn git_state(dir: &Path) -> (Option<String>, bool) {
    let git = |args: &[&str]| -> Option<String> {
        let out = std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| c.len() == 40);
    let modified = commit.is_some()
        && git(&[
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--ignore-submodules=all",
        ])
        .is_some_and(|s| !s.is_empty());
    (commit, modified)
}

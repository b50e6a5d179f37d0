//! Headless Chromium, for the report's tests and its render benchmark.

use std::path::Path;
use std::process::{Command, Stdio};

/// The first Chromium on the PATH.
pub fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// The DOM of `page` (with a URL `fragment`, e.g. `#brush=…`) once its
/// scripts have run, in a profile under `profile`.
pub fn dom(chromium: &str, page: &Path, fragment: &str, profile: &Path) -> String {
    let url = format!(
        "file://{}{fragment}",
        std::fs::canonicalize(page).unwrap().display()
    );
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=20000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(["--dump-dom", &url])
        .stderr(Stdio::null())
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout).into_owned()
}

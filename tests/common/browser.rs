//! Headless Chromium for the page tests: the page's DOM after its scripts ran, and
//! screenshots. Without Chromium the tests skip, unless `DESCRY_REQUIRE_BROWSER=1` (CI,
//! after `scripts/setup.sh --browser`) makes them fail.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Chromium's path, or `None` (after saying so) where it is missing and not required.
pub fn chromium() -> Option<PathBuf> {
    let found = ["chromium", "chromium-browser", "google-chrome"].iter().find_map(|name| {
        let out = Command::new("sh").args(["-c", &format!("command -v {name}")]).output().ok()?;
        let path = String::from_utf8_lossy(&out.stdout).trim().to_string();
        (!path.is_empty()).then(|| PathBuf::from(path))
    });
    if found.is_none() {
        assert!(
            std::env::var("DESCRY_REQUIRE_BROWSER").as_deref() != Ok("1"),
            "DESCRY_REQUIRE_BROWSER=1 but no Chromium on PATH: run scripts/setup.sh --browser"
        );
        eprintln!("skipped: no Chromium on PATH (scripts/setup.sh --browser installs it)");
    }
    found
}

fn headless(chromium: &Path, profile: &Path) -> Command {
    let mut cmd = Command::new(chromium);
    cmd.args(["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", profile.display()));
    cmd
}

/// The DOM of `url` once its scripts have settled (up to 30 s of virtual time).
pub fn dom(chromium: &Path, profile: &Path, url: &str) -> String {
    let out = headless(chromium, profile)
        .args(["--virtual-time-budget=30000", "--dump-dom", url])
        .output()
        .expect("chromium starts");
    assert!(out.status.success(), "chromium failed on {url}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A `width`×`height` PNG screenshot of `url` written to `png`.
pub fn screenshot(chromium: &Path, profile: &Path, url: &str, png: &Path, (width, height): (u32, u32)) {
    let out = headless(chromium, profile)
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("--window-size={width},{height}"))
        .args(["--virtual-time-budget=10000", url])
        .output()
        .expect("chromium starts");
    assert!(
        out.status.success() && png.is_file(),
        "chromium could not screenshot {url}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The text of the element with `id` in `dom` (first match; entities left as they are).
pub fn element_text<'a>(dom: &'a str, tag: &str, id: &str) -> Option<&'a str> {
    let open = format!("<{tag} id=\"{id}\">");
    let start = dom.find(&open)? + open.len();
    let end = dom[start..].find(&format!("</{tag}>"))? + start;
    Some(&dom[start..end])
}

/// Whether `image` appears in `shot` at its natural size (every pixel of a 12×12 patch at
/// its centre and its four corners within 4 levels per channel).
pub fn shows(shot: &image::RgbImage, image: &image::RgbImage) -> bool {
    let (w, h) = image.dimensions();
    let (cx, cy) = (w / 2, h / 2);
    let mut probe: Vec<(u32, u32)> =
        (0..12).flat_map(|j| (0..12).map(move |i| (cx.saturating_sub(6) + i, cy.saturating_sub(6) + j))).collect();
    probe.extend([(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)]);
    probe.retain(|&(x, y)| x < w && y < h);
    let close = |a: &image::Rgb<u8>, b: &image::Rgb<u8>| a.0.iter().zip(b.0).all(|(&p, q)| p.abs_diff(q) <= 4);
    let (sw, sh) = shot.dimensions();
    (0..sh.saturating_sub(h)).any(|oy| {
        (0..sw.saturating_sub(w))
            .any(|ox| probe.iter().all(|&(x, y)| close(shot.get_pixel(ox + x, oy + y), image.get_pixel(x, y))))
    })
}

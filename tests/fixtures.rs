//! The frames bundled for the quickstart graph are exactly what the procedural generator
//! makes (so their provenance is this repository). Set DESCRY_REGENERATE_FIXTURES=1 to
//! rewrite them after changing the generator.

mod common;

#[test]
fn quickstart_frames_match_the_generator() {
    let dir = common::repo().join("graphs/data/quickstart-frames");
    let frames = common::moving_shapes(8, 96, 72);
    if std::env::var_os("DESCRY_REGENERATE_FIXTURES").is_some() {
        common::write_frames(&dir, &frames);
    }
    for (i, expected) in frames.iter().enumerate() {
        let path = dir.join(format!("{i:06}.png"));
        let got = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8();
        assert_eq!(&got, expected, "{} differs from the generator", path.display());
    }
}

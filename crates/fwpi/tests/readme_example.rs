//! The README's library example is `examples/readme.rs`, quoted whole, so that it compiles as
//! written (cargo builds examples with the tests) and a reader can paste it into a fresh crate.

use std::path::Path;

#[test]
fn the_readme_quotes_the_example_file_verbatim() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("../../README.md")).expect("README.md");
    let example = std::fs::read_to_string(root.join("examples/readme.rs")).expect("example");
    let quoted = format!("```rust\n{example}```");
    assert!(
        readme.contains(&quoted),
        "README.md must quote crates/fwpi/examples/readme.rs whole in a ```rust block"
    );
}

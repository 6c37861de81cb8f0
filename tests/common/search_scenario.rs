//! A pick-point search scenario written for a test: the shipped robot (URDF, drives,
//! tool frame `wrist_end`) and the test's own sections, in a directory of its own (tests
//! run in parallel).

use std::path::PathBuf;

/// Write `name = ..., kind = "pick_point_search"`, the `[robot]` section and `sections`
/// (TOML: `[stack]`, `[search]`, ...) to `pe-<tag>-<pid>-<name>/s.toml` under the
/// temporary directory; the file's path.
pub fn search_scenario(tag: &str, name: &str, sections: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pe-{tag}-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let text = format!(
        "name = \"{name}\"\nkind = \"pick_point_search\"\n[robot]\nurdf = \"{root}/robots/palletizer.urdf\"\ndrives = \"{root}/robots/palletizer.drives.toml\"\ntool_frame = \"wrist_end\"\n{sections}"
    );
    let p = dir.join("s.toml");
    std::fs::write(&p, text).unwrap();
    p
}

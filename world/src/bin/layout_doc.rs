//! Writes docs/observation_layout.md from the one layout definition in the world.

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/observation_layout.md");
    let text = soccer_world::observation::layout_markdown();
    let tmp = format!("{path}.tmp");
    if let Err(e) = std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, path)) {
        eprintln!("error: writing {path}: {e}");
        std::process::exit(1);
    }
    println!("wrote {path}");
}

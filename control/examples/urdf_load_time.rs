//! Times URDF loading on generated worst cases, to check that it is linear in the file size:
//! `cargo run --release -p brace-control --example urdf_load_time -- chain 20000`
//! (`chain N`: an arm whose tip hangs below N fixed links in a chain; `star N`: N fixed links on
//! the base; `nested N`: N nested unknown elements inside `<robot>`).
use brace_control::{urdf_root_and_leaves, Model};
use std::fmt::Write;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = args.get(1).map_or("chain", String::as_str);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let mut text = String::from("<robot name=\"big\">\n<link name=\"base\"/>\n<link name=\"l0\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n<joint name=\"j0\" type=\"revolute\"><parent link=\"base\"/><child link=\"l0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint>\n");
    let tip = match kind {
        "nested" => {
            text.push_str(&"<x>".repeat(n));
            text.push_str(&"</x>".repeat(n));
            "l0".to_string()
        }
        _ => {
            for i in 1..=n {
                let parent = if kind == "star" { "l0".to_string() } else { format!("l{}", i - 1) };
                let _ = writeln!(text, "<link name=\"l{i}\"/><joint name=\"f{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"l{i}\"/><origin xyz=\"0 0 0.001\"/></joint>");
            }
            if kind == "star" {
                "l1".to_string()
            } else {
                format!("l{n}")
            }
        }
    };
    text.push_str("</robot>\n");
    // Removed when `dir` drops, also if a step below panics.
    let dir = brace_testkit::TempDir::new("urdf-load-time");
    let path = dir.join("big.urdf");
    std::fs::write(&path, &text).expect("write the generated URDF");
    let started = Instant::now();
    let tree = urdf_root_and_leaves(&path).map(|(root, leaves)| (root, leaves.len()));
    let tree_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let model = Model::from_urdf_file(&path, "base", &tip);
    let load_s = started.elapsed().as_secs_f64();
    println!(
        "{kind} {n}: {} bytes; urdf_root_and_leaves {tree_s:.3} s ({:?}); Model::from_urdf_file {load_s:.3} s ({})",
        text.len(),
        tree.as_ref().map_err(|e| e.to_string()),
        match &model {
            Ok(m) => format!("{} joints, {} frames", m.nv(), m.frames.len()),
            Err(e) => {
                let s = e.to_string();
                s.chars().take(200).collect()
            }
        }
    );
}

//! Property-based fuzzing of the URDF reader and the scenario reader: random bytes and
//! structured mutations of the shipped files. Every case must
//!
//! - not panic;
//! - stay within a work budget (the readers' `limits::work` counter: elements visited, ancestor
//!   and tree-walk steps, IK iterations) and a memory budget (peak live bytes on this thread,
//!   counted by the allocator below), both linear in the input size: counters, not wall time;
//! - give either a valid result or an error that names a line, a field or an element.
//!
//! 64 cases per property by default (CI); more with `PROPTEST_CASES=5000 cargo test --release -p
//! brace-control --test fuzz_readers`.

use brace_control::limits::work;
use brace_control::scenario::Scenario;
use brace_control::Model;
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

/// Counts live and peak bytes per thread (the readers are single-threaded).
struct Counting;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn account(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let now = live.get() + delta;
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        account(layout.size() as isize);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        account(-(layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        account(new_size as isize - layout.size() as isize);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `f`; returns its result, the work units it charged and its peak extra live bytes.
fn metered<R>(f: impl FnOnce() -> R) -> (R, u64, usize) {
    let start = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(start));
    let (result, units) = work::measure(f);
    let peak = PEAK.with(Cell::get) - start;
    (result, units, peak.max(0) as usize)
}

/// Work budget: linear in the input, plus IK (at most 2000 iterations per solve).
fn work_budget(len: usize) -> u64 {
    20 * len as u64 + 5_000
}

/// Memory budget: linear in the input (the two XML trees, urdf-rs's re-serialised copy, the
/// model), plus a constant.
fn memory_budget(len: usize) -> usize {
    200 * len + (8 << 20)
}

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// An error names where: `file:line`, `line N`, a field, or a named element or frame.
fn names_a_place(message: &str, file: &str) -> bool {
    let after_file = message.split(file).skip(1).any(|rest| rest.starts_with(':') && rest[1..].starts_with(|c: char| c.is_ascii_digit()));
    after_file
        || message.contains("line ")
        || message.contains("field `")
        || message.contains("field ")
        || ["link '", "joint '", "frame '", "named '"].iter().any(|p| message.contains(p))
        || message.contains(" at ") && message.chars().any(|c| c.is_ascii_digit())
        || message.contains("larger than the limit")
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64)
}

/// One edit of a text.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the `k`-th number with this text.
    Number(usize, &'static str),
    /// Delete line `k`.
    DeleteLine(usize),
    /// Duplicate line `k`.
    DuplicateLine(usize),
    /// Swap lines `a` and `b`.
    SwapLines(usize, usize),
    /// Cut the text at this fraction of its length.
    Truncate(f64),
    /// Insert this junk at this fraction of the length.
    Insert(f64, String),
}

const STRANGE: [&str; 16] =
    ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-0", "1e-320", "1e9", "-1e9", "", "abc", "1 2", "0x10", "\"5\"", "1e400"];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0..STRANGE.len()).prop_map(|(k, s)| Mutation::Number(k, STRANGE[s])),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (0.0..1.0f64).prop_map(Mutation::Truncate),
        (0.0..1.0f64, "[<>/=\"a-z0-9 \\[\\]\n]{0,24}").prop_map(|(f, s)| Mutation::Insert(f, s)),
    ]
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    let n = lines.len().max(1);
    match m {
        Mutation::Number(k, with) => {
            // Number tokens: maximal runs of [0-9.eE+-] that contain a digit.
            let bytes = text.as_bytes();
            let mut spans = Vec::new();
            let mut i = 0;
            while i < bytes.len() {
                if bytes[i].is_ascii_digit() {
                    let mut a = i;
                    while a > 0 && matches!(bytes[a - 1], b'-' | b'+' | b'.') {
                        a -= 1;
                    }
                    let mut b = i;
                    while b < bytes.len() && (bytes[b].is_ascii_digit() || matches!(bytes[b], b'.' | b'e' | b'E' | b'-' | b'+')) {
                        b += 1;
                    }
                    spans.push((a, b));
                    i = b;
                } else {
                    i += 1;
                }
            }
            match spans.get(k % spans.len().max(1)) {
                Some(&(a, b)) => format!("{}{with}{}", &text[..a], &text[b..]),
                None => text.to_string(),
            }
        }
        Mutation::DeleteLine(k) => {
            lines.remove(k % n.min(lines.len().max(1)));
            lines.join("\n")
        }
        Mutation::DuplicateLine(k) => {
            let k = k % n;
            if let Some(&l) = lines.get(k) {
                lines.insert(k, l);
            }
            lines.join("\n")
        }
        Mutation::SwapLines(a, b) => {
            if !lines.is_empty() {
                let (a, b) = (a % lines.len(), b % lines.len());
                lines.swap(a, b);
            }
            lines.join("\n")
        }
        Mutation::Truncate(f) => text[..floor_boundary(text, (text.len() as f64 * f) as usize)].to_string(),
        Mutation::Insert(f, junk) => {
            let at = floor_boundary(text, (text.len() as f64 * f) as usize);
            format!("{}{junk}{}", &text[..at], &text[at..])
        }
    }
}

/// The shipped robots with their chains.
const ROBOTS: [(&str, &str, &str); 3] = [
    ("sawyer.urdf", "right_arm_base_link", "right_hand"),
    ("arm6.urdf", "base_link", "frame6"),
    ("arm6-ball.urdf", "base_link", "virtual_ee"),
];
const SCENARIOS: [&str; 3] = ["heavy-lift", "blasting-a", "blasting-b"];

fn check_urdf(text: &str, base: &str, tip: &str) -> Result<(), TestCaseError> {
    let file = "fuzz.urdf";
    let (result, units, peak) = metered(|| std::panic::catch_unwind(|| Model::from_urdf_str(text, file, base, tip)));
    let result = result.map_err(|_| TestCaseError::fail(format!("panic on\n{text}")))?;
    prop_assert!(units <= work_budget(text.len()), "{units} work units for {} bytes", text.len());
    prop_assert!(peak <= memory_budget(text.len()), "{peak} bytes peak for {} bytes", text.len());
    match result {
        Ok(model) => {
            prop_assert!(!model.frames.is_empty() && model.total_mass().is_finite());
            for j in &model.joints {
                prop_assert!(j.limits.upper - j.limits.lower >= brace_control::limits::MIN_JOINT_RANGE, "joint {} range", j.name);
                prop_assert!(j.damping.is_finite() && j.placement.translation.iter().all(|v| v.is_finite()));
            }
        }
        Err(e) => {
            let message = e.to_string();
            prop_assert!(message.contains(file), "does not name the file: {message}");
            prop_assert!(names_a_place(&message, file), "names no line, field or element: {message}");
            prop_assert!(message.len() < 4000, "{} bytes of message", message.len());
        }
    }
    Ok(())
}

fn check_scenario(text: &str, name: &str) -> Result<(), TestCaseError> {
    let path = root().join(format!("robots/scenarios/{name}.toml"));
    let (result, units, peak) = metered(|| std::panic::catch_unwind(|| Scenario::from_str(text, Path::new(&path))));
    let result = result.map_err(|_| TestCaseError::fail(format!("panic on\n{text}")))?;
    // The robot file is read too: its size counts.
    let robot_bytes = 40_000;
    prop_assert!(units <= work_budget(text.len() + robot_bytes), "{units} work units");
    prop_assert!(peak <= memory_budget(text.len() + robot_bytes), "{peak} bytes peak");
    match result {
        Ok(s) => {
            prop_assert!(s.duration > 0.0 && s.q0.iter().all(|v| v.is_finite()));
            prop_assert!(brace_control::limits::run_size(s.duration, s.control_rate, s.plant_rate, s.record_rate).is_ok());
        }
        Err(e) => {
            let message = e.to_string();
            prop_assert!(message.contains(&format!("{name}.toml")), "does not name the file: {message}");
            prop_assert!(names_a_place(&message, &format!("{name}.toml")), "names no line or field: {message}");
            prop_assert!(message.len() < 4000, "{} bytes of message", message.len());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn urdf_reader_survives_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let text = String::from_utf8_lossy(&bytes);
        check_urdf(&text, "base", "tip")?;
        check_urdf(&format!("<robot name=\"r\">{text}</robot>"), "base", "tip")?;
    }

    #[test]
    fn urdf_reader_survives_mutated_robots(robot in 0..ROBOTS.len(), edits in proptest::collection::vec(mutation(), 1..4)) {
        let (file, base, tip) = ROBOTS[robot];
        let mut text = std::fs::read_to_string(root().join("robots").join(file)).unwrap();
        for m in &edits {
            text = apply(&text, m);
        }
        check_urdf(&text, base, tip)?;
    }

    #[test]
    fn scenario_reader_survives_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        check_scenario(&String::from_utf8_lossy(&bytes), "blasting-b")?;
    }

    #[test]
    fn scenario_reader_survives_mutated_scenarios(which in 0..SCENARIOS.len(), edits in proptest::collection::vec(mutation(), 1..4)) {
        let name = SCENARIOS[which];
        let mut text = std::fs::read_to_string(root().join(format!("robots/scenarios/{name}.toml"))).unwrap();
        for m in &edits {
            text = apply(&text, m);
        }
        check_scenario(&text, name)?;
    }
}

#[test]
fn the_meters_count() {
    // The allocator counts this thread's bytes, and the work counter counts loader steps: a
    // budget that cannot be exceeded would make the properties above vacuous.
    let (_, _, peak) = metered(|| vec![0u8; 1 << 20]);
    assert!(peak >= 1 << 20, "{peak}");
    let text = std::fs::read_to_string(root().join("robots/sawyer.urdf")).unwrap();
    let (model, units, peak) = metered(|| Model::from_urdf_str(&text, "sawyer.urdf", "right_arm_base_link", "right_hand"));
    assert_eq!(model.unwrap().nv(), 7);
    assert!(units > 20 && units < work_budget(text.len()), "{units}");
    assert!(peak > text.len() && peak < memory_budget(text.len()), "{peak}");
}

#[test]
fn simulation_memory_does_not_grow_with_the_run() {
    // Rows must not be reserved up front (a long run would ask for 15 GB): they stream to the
    // sink and the plot copy saturates at MAX_PLOT_ROWS: a run twice as long peaks at the same
    // memory (both runs here record more rows than the plot copy keeps).
    let path = root().join("robots/scenarios/blasting-b.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace("record_rate = 100.0", "record_rate = 1000.0");
    let peak_for = |duration: &str| {
        let s = Scenario::from_str(&text.replace("duration = 10.0", &format!("duration = {duration}")), &path).unwrap();
        let mut rows = 0u64;
        let (result, _, peak) = metered(|| {
            brace_control::simulation::simulate_with(
                &s,
                brace_control::controllers::Method::MkeDamped,
                |_| {},
                |_| {
                    rows += 1;
                    Ok::<(), String>(())
                },
            )
        });
        result.unwrap();
        (rows, peak)
    };
    let (rows_a, peak_a) = peak_for("4.2");
    let (rows_b, peak_b) = peak_for("8.4");
    assert_eq!((rows_a, rows_b), (4200, 8400));
    assert!(peak_a < 8 << 20, "{peak_a} bytes peak");
    assert!((peak_b as f64) < 1.1 * peak_a as f64, "peak {peak_a} bytes for {rows_a} rows, {peak_b} for {rows_b}");
}

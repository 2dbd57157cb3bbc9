//! docs/protocol.md's generated block is the variable table's current content.

mod common;

use brace_control::scenario::{ControllerSetup, Scenario};
use brace_service::docs::{generated, BEGIN, END};
use common::{repo, scenario};

#[test]
fn protocol_page_is_current() {
    let names = ["heavy-lift", "blasting-a", "blasting-b"];
    let setups: Vec<ControllerSetup> = names.iter().map(|n| Scenario::load(scenario(n)).unwrap().controller_setup()).collect();
    let files: Vec<String> = names.iter().map(|n| format!("robots/scenarios/{n}.toml")).collect();
    let list: Vec<(&str, &ControllerSetup)> = files.iter().map(String::as_str).zip(setups.iter()).collect();
    let block = generated(&list).unwrap();
    let path = repo().join("docs/protocol.md");
    let page = std::fs::read_to_string(&path).unwrap();
    let (start, end) = (page.find(BEGIN).expect("BEGIN marker"), page.find(END).expect("END marker") + END.len());
    let current = &page[start..end];
    if std::env::var_os("BRACE_WRITE_DOCS").is_some() {
        std::fs::write(&path, format!("{}{block}{}", &page[..start], &page[end..])).unwrap();
        return;
    }
    assert!(current == block, "docs/protocol.md is stale: run BRACE_WRITE_DOCS=1 cargo test -p brace-service --test protocol_doc");
}

//! `brace-service bench` (written below).
use clap::Args;

/// Arguments of `bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {}

/// Arguments of `echo`.
#[derive(Args, Debug)]
pub struct EchoArgs {}

/// Runs the benchmark.
pub fn run(_: &BenchArgs) -> Result<(), String> {
    Err("not yet".into())
}

/// Runs the echo.
pub fn echo(_: &EchoArgs) -> Result<(), String> {
    Err("not yet".into())
}

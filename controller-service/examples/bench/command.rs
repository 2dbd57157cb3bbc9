//! Everything the benchmark reads from or does with a command, in one place: the sequence number
//! that matches a command to its state, the torques the plant holds, and the encoded size that the
//! echoes answer with. The rest of the benchmark never touches the command type.

use brace_service::codec::Format;
use brace_service::command::Command;

/// A decoded command's sequence number and joint torques (`name` order), or `None` when the
/// payload is not a command.
pub fn seq_and_effort(format: Format, bytes: &[u8]) -> Option<(u64, Vec<f64>)> {
    let command = Command::decode(format, bytes).ok()?;
    Some((command.seq, command.outputs.tau))
}

/// The size (bytes) of `command` encoded in `format`.
pub fn encoded_len(command: &Command, format: Format) -> usize {
    let mut out = Vec::new();
    command.encode_into(format, &mut out);
    out.len()
}

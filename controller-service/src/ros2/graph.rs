//! What makes the service a node of the ROS 2 graph on rmw_zenoh: the liveliness tokens of the
//! node, its subscription and its publisher (what `ros2 node list` and `ros2 topic list` read), the
//! publisher's GID, and the attachment every rmw_zenoh sample carries.
//!
//! Tokens (rmw_zenoh's design document, "Graph cache"), names mangled `/` -> `%`:
//!
//! ```text
//! @ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>
//! @ros2_lv/<domain>/<zid>/<node id>/<entity id>/MS|MP/<enclave>/<namespace>/<node>/<topic>/<type>/<hash>/<qos>
//! ```
//!
//! Ids count up from 0 per Zenoh session over nodes and entities alike (a node's token repeats its
//! own id). The GID of an entity is the XXH3-128 hash of its token, low 64 bits then high 64 bits,
//! little endian, as rmw_zenoh computes it; rmw_zenoh subscribers only require it to be unique.

use super::names::{mangle, MessageType};
use crate::codec::FieldError;

/// The QoS chunk of the service's subscription and publisher: reliable (1), volatile (2), keep last
/// (1) with depth 1; deadline, lifespan and liveliness at their defaults. Written out rather than
/// left empty (rmw_zenoh leaves a field empty when it equals its own default, and the defaults
/// have changed between releases). Depth 1: a controller uses only the newest joint state and a
/// robot only the newest command.
pub const QOS: &str = "1:2:1,1:,:,:,,";

/// The enclave, mangled: no SROS 2 enclave.
const ENCLAVE: &str = "%";

/// One ROS 2 node of the service: its token keys and its publisher's GID.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeTokens {
    /// The node's token.
    pub node: String,
    /// The subscription's token (joint states).
    pub subscription: String,
    /// The publisher's token (commands).
    pub publisher: String,
    /// The publisher's GID (in every command's attachment).
    pub publisher_gid: [u8; 16],
}

/// An entity of a node: its topic and type.
pub struct Entity<'a> {
    /// Absolute topic name.
    pub topic: &'a str,
    /// Its message type.
    pub ty: &'a MessageType,
}

impl NodeTokens {
    /// The tokens of node `name` in `namespace` ("" or `/a/b`) with ids `node_id`, `node_id + 1`
    /// (subscription) and `node_id + 2` (publisher), on the session `zid`.
    pub fn new(domain: u32, zid: &str, node_id: u64, namespace: &str, name: &str, sub: Entity, publ: Entity) -> NodeTokens {
        let head = |id: u64, kind: &str| format!("@ros2_lv/{domain}/{zid}/{node_id}/{id}/{kind}/{ENCLAVE}/{}/{name}", mangle(namespace));
        let entity =
            |id: u64, kind: &str, e: &Entity| format!("{}/{}/{}/{}/{QOS}", head(id, kind), mangle(e.topic), e.ty.dds_name, e.ty.hash);
        let publisher = entity(node_id + 2, "MP", &publ);
        NodeTokens { node: head(node_id, "NN"), subscription: entity(node_id + 1, "MS", &sub), publisher_gid: gid(&publisher), publisher }
    }
}

/// The GID of the entity whose token is `token`.
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// Length of an rmw_zenoh attachment.
pub const ATTACHMENT_LEN: usize = 33;

/// The attachment rmw_zenoh requires on every sample (since rmw_zenoh 0.2.4 in Jazzy; Kilted,
/// Rolling): the zenoh-ext serialization of `(int64 sequence_number, int64 source_timestamp_ns,
/// [u8; 16] source_gid)`: 8 + 8 bytes little endian, the array's length as a varint (16), the 16
/// bytes. rmw_zenoh subscribers drop a sample without it.
pub fn attachment(seq: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> [u8; ATTACHMENT_LEN] {
    let mut out = [0u8; ATTACHMENT_LEN];
    out[..8].copy_from_slice(&seq.to_le_bytes());
    out[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    out[16] = 16;
    out[17..].copy_from_slice(gid);
    out
}

/// A received sample's attachment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number (from 1).
    pub seq: i64,
    /// When it was published (ns since the Unix epoch).
    pub source_timestamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Reads an rmw_zenoh attachment (`None`: the sample has none).
pub fn read_attachment(bytes: Option<&[u8]>) -> Result<Attachment, FieldError> {
    let Some(b) = bytes else {
        return Err(FieldError::new(
            "attachment",
            "missing: rmw_zenoh samples carry (int64 sequence_number, int64 source_timestamp, [u8; 16] gid), 33 bytes",
        ));
    };
    if b.len() != ATTACHMENT_LEN || b[16] != 16 {
        return Err(FieldError::new(
            "attachment",
            format!(
                "{} bytes{}: expected rmw_zenoh's 33 (int64 sequence_number, int64 source_timestamp, 16 then the 16-byte gid; \
                 rmw_zenoh before 0.2.4 wrote another layout)",
                b.len(),
                if b.len() > 16 { format!(", byte 16 = {}", b[16]) } else { String::new() }
            ),
        ));
    }
    let seq = i64::from_le_bytes(b[..8].try_into().expect("8 bytes"));
    if seq < 0 {
        return Err(FieldError::new("attachment.sequence_number", format!("{seq}: negative")));
    }
    Ok(Attachment {
        seq,
        source_timestamp_ns: i64::from_le_bytes(b[8..16].try_into().expect("8 bytes")),
        gid: b[17..].try_into().expect("16 bytes"),
    })
}

#[cfg(test)]
mod tests {
    use super::super::names::{FLOAT64_MULTI_ARRAY, JOINT_STATE};
    use super::*;

    #[test]
    fn tokens_and_attachment_layout() {
        let t = NodeTokens::new(
            3,
            "aac3178e146ba6f1fc6e6a4085e77f21",
            0,
            "/lab",
            "brace_controller",
            Entity { topic: "/joint_states", ty: &JOINT_STATE },
            Entity { topic: "/effort_controller/commands", ty: &FLOAT64_MULTI_ARRAY },
        );
        assert_eq!(t.node, "@ros2_lv/3/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%lab/brace_controller");
        assert_eq!(
            t.subscription,
            format!("@ros2_lv/3/aac3178e146ba6f1fc6e6a4085e77f21/0/1/MS/%/%lab/brace_controller/%joint_states/sensor_msgs::msg::dds_::JointState_/{}/{QOS}", JOINT_STATE.hash)
        );
        assert!(t
            .publisher
            .contains("/0/2/MP/%/%lab/brace_controller/%effort_controller%commands/std_msgs::msg::dds_::Float64MultiArray_/"));
        // XXH3-128 of the empty input (the reference implementation's test vector).
        assert_eq!(xxhash_rust::xxh3::xxh3_128(b""), 0x99aa06d3014798d86001c324468d497f);
        assert_eq!(t.publisher_gid, gid(&t.publisher));
        let a = attachment(5, -7, &t.publisher_gid);
        // zenoh-ext's own serializer of the same tuple writes the same bytes.
        assert_eq!(zenoh_ext::z_serialize(&(5i64, -7i64, t.publisher_gid)).to_bytes().as_ref(), &a[..]);
        assert_eq!(a[16], 16);
        assert_eq!(read_attachment(Some(&a)).unwrap(), Attachment { seq: 5, source_timestamp_ns: -7, gid: t.publisher_gid });
        assert_eq!(read_attachment(None).unwrap_err().field, "attachment");
        assert!(read_attachment(Some(&a[..32])).unwrap_err().message.contains("32 bytes"));
        assert_eq!(read_attachment(Some(&attachment(-1, 0, &[0; 16]))).unwrap_err().field, "attachment.sequence_number");
    }
}

//! What a Brace FMU (FMI 2.0 Co-Simulation) contains, generated from the controller runtime's
//! variable table: `modelDescription.xml`, `documentation/index.html`, the files under
//! `resources/` and the GUID, a hash of all of them.
//!
//! Plain text generation, no FMI runtime code: `brace fmu` packs these files, and the FMU
//! (`fmu-export/`) regenerates the description from its resources at `fmi2Instantiate` and checks
//! that its hash is the GUID the importer passes. Neither shell imports the other.
//!
//! Resources (`resources/` of the FMU):
//!
//! | file | what |
//! |---|---|
//! | `brace-fmu.toml` | [`FmuConfig`]: the method and the file names |
//! | `scenario.toml` | the scenario, its `robot` key pointing at `robot.urdf` |
//! | `robot.urdf` | the robot |

mod description;
mod documentation;
pub mod fmi3;

pub use description::{model_description, xml_escape};
pub use documentation::documentation_html;
pub use fmi3::model_description_3;

use brace_control::controllers::Method;
use brace_control::runtime::{Runtime, RuntimeError, RuntimeOptions};
use brace_control::scenario::{Scenario, ScenarioError};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The configuration file under `resources/`.
pub const CONFIG_FILE: &str = "brace-fmu.toml";
/// The scenario under `resources/`.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// The robot under `resources/`.
pub const ROBOT_FILE: &str = "robot.urdf";
/// The largest resource file read (bytes).
pub const MAX_RESOURCE_BYTES: u64 = 64 << 20;

/// `resources/brace-fmu.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuConfig {
    /// The model identifier (the shared library's name).
    pub model_identifier: String,
    /// Start value of the `method` parameter, as on the command line.
    pub method: String,
    /// The Brace version that packed it.
    pub brace_version: String,
}

/// Why an FMU cannot be packed or its resources not read.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    /// A file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A file too large to be a resource.
    #[error("{file}: {size} bytes, more than the {MAX_RESOURCE_BYTES} a resource may have")]
    TooLarge {
        /// File.
        file: PathBuf,
        /// Size.
        size: u64,
    },
    /// The scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A resource file with wrong content.
    #[error("{file}: {problem}")]
    Bad {
        /// File.
        file: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The runtime refused the configuration.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
}

/// Everything an FMU holds except the shared library.
#[derive(Clone, Debug)]
pub struct FmuContents {
    /// A valid C identifier, from the scenario name.
    pub model_identifier: String,
    /// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`, a SHA-256 prefix of the description and resources.
    pub guid: String,
    /// `modelDescription.xml`.
    pub model_description: String,
    /// The FMI 3.0 face: `{xxxxxxxx-...}`, a SHA-256 prefix of its description and the resources.
    pub instantiation_token: String,
    /// The FMI 3.0 face's `modelDescription.xml`.
    pub model_description_3: String,
    /// `documentation/index.html`.
    pub documentation: String,
    /// Files under `resources/`: (name, bytes), in hash order.
    pub resources: Vec<(String, Vec<u8>)>,
    /// The resolved scenario (robot from `resources/robot.urdf`'s content).
    pub scenario: Scenario,
    /// `resources/brace-fmu.toml`.
    pub config: FmuConfig,
    /// The start method.
    pub method: Method,
}

/// The scenario name as a C identifier: letters, digits and `_`, not starting with a digit.
pub fn model_identifier(scenario_name: &str) -> String {
    let mut id: String = scenario_name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    if id.is_empty() || id.starts_with(|c: char| c.is_ascii_digit()) {
        id.insert(0, '_');
    }
    id
}

/// A regular file's bytes, at most [`MAX_RESOURCE_BYTES`]: anything else (a device, a FIFO) is
/// refused before it is opened ([`brace_control::limits::open_regular`]), and at most the limit
/// plus one byte is read whatever the file's size says.
fn read_bounded(path: &Path) -> Result<Vec<u8>, PackageError> {
    use std::io::Read;
    let io = |source| PackageError::Io { file: path.to_path_buf(), source };
    let file = brace_control::limits::open_regular(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if size > MAX_RESOURCE_BYTES {
        return Err(PackageError::TooLarge { file: path.to_path_buf(), size });
    }
    let mut bytes = Vec::new();
    file.take(MAX_RESOURCE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_RESOURCE_BYTES {
        return Err(PackageError::TooLarge { file: path.to_path_buf(), size: bytes.len() as u64 });
    }
    Ok(bytes)
}

/// Reads a scenario file for packing: its text with `robot` pointing at [`ROBOT_FILE`] and the
/// robot's bytes.
fn scenario_resources(scenario_path: &Path) -> Result<(String, Vec<u8>, Scenario), PackageError> {
    let bytes = read_bounded(scenario_path)?;
    let text =
        String::from_utf8(bytes).map_err(|_| PackageError::Bad { file: scenario_path.into(), problem: "is not UTF-8 text".into() })?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| PackageError::Bad { file: scenario_path.into(), problem: e.to_string() })?;
    let robot = table
        .get("robot")
        .and_then(|v| v.as_str())
        .ok_or_else(|| PackageError::Bad { file: scenario_path.into(), problem: "field `robot`: expected the URDF path".into() })?
        .to_string();
    let robot_path = scenario_path.parent().unwrap_or(Path::new(".")).join(&robot);
    let urdf = read_bounded(&robot_path)?;
    // Resolved against the real robot file, as the FMU resolves against its copy of the same bytes.
    let scenario = Scenario::from_str(&text, scenario_path)?;
    table.insert("robot".into(), toml::Value::String(ROBOT_FILE.into()));
    let rewritten = format!(
        "# Packed by brace {} from {} (robot {}); `robot` points at the copy beside this file.\n{}",
        env!("CARGO_PKG_VERSION"),
        scenario_path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        robot,
        toml::to_string(&table).map_err(|e| PackageError::Bad { file: scenario_path.into(), problem: e.to_string() })?
    );
    Ok((rewritten, urdf, scenario))
}

/// The GUID: SHA-256 over the description (with an empty guid) and each resource (name and
/// bytes, length-prefixed), its first 16 bytes as `{8-4-4-4-12}` hex.
pub fn guid(description_template: &str, resources: &[(String, Vec<u8>)]) -> String {
    let mut h = Sha256::new();
    let mut part = |bytes: &[u8]| {
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    part(b"brace-fmu-guid-1");
    part(description_template.as_bytes());
    for (name, bytes) in resources {
        part(name.as_bytes());
        part(bytes);
    }
    let d = h.finalize();
    let hex: String = d[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!("{{{}-{}-{}-{}-{}}}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32])
}

/// Builds the contents from resolved parts (shared by packing and the check at instantiation).
fn assemble(scenario: Scenario, config: FmuConfig, resources: Vec<(String, Vec<u8>)>) -> Result<FmuContents, PackageError> {
    let method: Method = config
        .method
        .parse()
        .map_err(|e: String| PackageError::Bad { file: CONFIG_FILE.into(), problem: format!("field `method`: {e}") })?;
    let runtime = Runtime::new(&scenario.controller_setup(), RuntimeOptions::new(method))?;
    let template = model_description(&runtime, &scenario, &config.model_identifier, "");
    let guid = guid(&template, &resources);
    let model_description = model_description(&runtime, &scenario, &config.model_identifier, &guid);
    let template = model_description_3(&runtime, &scenario, &config.model_identifier, "");
    let instantiation_token = self::guid(&template, &resources);
    let model_description_3 = model_description_3(&runtime, &scenario, &config.model_identifier, &instantiation_token);
    let documentation = documentation_html(&runtime, &scenario, &config.model_identifier, &guid);
    Ok(FmuContents {
        model_identifier: config.model_identifier.clone(),
        guid,
        model_description,
        instantiation_token,
        model_description_3,
        documentation,
        resources,
        scenario,
        config,
        method,
    })
}

/// What `brace fmu SCENARIO --method M` packs (without the shared library).
pub fn stage(scenario_path: &Path, method: Method) -> Result<FmuContents, PackageError> {
    let (scenario_text, urdf, scenario) = scenario_resources(scenario_path)?;
    let config = FmuConfig {
        model_identifier: model_identifier(&scenario.name),
        method: method.name().to_string(),
        brace_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let config_text = toml::to_string(&config).map_err(|e| PackageError::Bad { file: CONFIG_FILE.into(), problem: e.to_string() })?;
    let resources = vec![
        (CONFIG_FILE.to_string(), config_text.into_bytes()),
        (SCENARIO_FILE.to_string(), scenario_text.into_bytes()),
        (ROBOT_FILE.to_string(), urdf),
    ];
    assemble(scenario, config, resources)
}

/// Reads an unpacked FMU's `resources/` folder: the FMU calls this at `fmi2Instantiate`, then
/// compares [`FmuContents::guid`] with the GUID it was given.
pub fn load_resources(resources: &Path) -> Result<FmuContents, PackageError> {
    let config_path = resources.join(CONFIG_FILE);
    let config_bytes = read_bounded(&config_path)?;
    let config_text = std::str::from_utf8(&config_bytes)
        .map_err(|_| PackageError::Bad { file: config_path.clone(), problem: "is not UTF-8 text".into() })?;
    let config: FmuConfig =
        toml::from_str(config_text).map_err(|e| PackageError::Bad { file: config_path.clone(), problem: e.to_string() })?;
    let scenario_path = resources.join(SCENARIO_FILE);
    let scenario_bytes = read_bounded(&scenario_path)?;
    let robot_bytes = read_bounded(&resources.join(ROBOT_FILE))?;
    let scenario_text = std::str::from_utf8(&scenario_bytes)
        .map_err(|_| PackageError::Bad { file: scenario_path.clone(), problem: "is not UTF-8 text".into() })?;
    let scenario = Scenario::from_str(scenario_text, &scenario_path)?;
    let resources =
        vec![(CONFIG_FILE.to_string(), config_bytes), (SCENARIO_FILE.to_string(), scenario_bytes), (ROBOT_FILE.to_string(), robot_bytes)];
    assemble(scenario, config, resources)
}

/// Writes an unpacked FMU (everything but `binaries/`) under `dir`; for tests and tools that load
/// the FMU from a folder.
pub fn write_unpacked(contents: &FmuContents, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir.join("resources"))?;
    std::fs::create_dir_all(dir.join("documentation"))?;
    std::fs::write(dir.join("modelDescription.xml"), &contents.model_description)?;
    std::fs::write(dir.join("documentation/index.html"), &contents.documentation)?;
    for (name, bytes) in &contents.resources {
        std::fs::write(dir.join("resources").join(name), bytes)?;
    }
    Ok(())
}

/// A physical joint name or other segment as FMI's structured naming allows: an identifier, else
/// quoted (`'right-j0'`).
pub fn structured_segment(segment: &str) -> String {
    let ok = segment.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && segment.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        segment.to_string()
    } else {
        format!("'{}'", segment.replace('\\', "\\\\").replace('\'', "\\'"))
    }
}

/// A variable name of the table in FMI structured form (each dot-separated segment checked).
pub fn structured_name(name: &str) -> String {
    name.split('.').map(structured_segment).collect::<Vec<_>>().join(".")
}

/// The FMU's log categories (`fmi2SetDebugLogging` names) and what each carries.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logStatusWarning", "calls that returned fmi2Warning"),
    ("logStatusDiscard", "calls that returned fmi2Discard"),
    ("logStatusError", "calls that returned fmi2Error"),
    ("logStatusFatal", "calls that returned fmi2Fatal"),
    ("logCalls", "every FMI call with its arguments"),
    ("logAll", "all of the above"),
];

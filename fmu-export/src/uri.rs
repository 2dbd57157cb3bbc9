//! `fmuResourceLocation` is a URI (RFC 3986); we accept the `file` scheme: `file:///abs/path`,
//! `file://localhost/abs/path` and `file:/abs/path`, with `%XX` escapes decoded to bytes.

use std::ffi::OsString;
use std::os::unix::ffi::OsStringExt;
use std::path::PathBuf;

/// The local folder a `file:` URI names, or why it cannot be used.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let rest = match uri.get(..5) {
        Some(scheme) if scheme.eq_ignore_ascii_case("file:") => &uri[5..],
        _ => return Err(format!("fmuResourceLocation '{uri}' is not a file: URI")),
    };
    let path = if let Some(after) = rest.strip_prefix("//") {
        // authority: empty or localhost
        let slash = after.find('/').ok_or_else(|| format!("fmuResourceLocation '{uri}' has no path"))?;
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!("fmuResourceLocation '{uri}' names host '{host}'; only local files can be read"));
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("fmuResourceLocation '{uri}' is not an absolute file URI"));
    }
    // Query and fragment are not part of a path.
    if path.contains(['?', '#']) {
        return Err(format!("fmuResourceLocation '{uri}' has a query or fragment"));
    }
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok()).and_then(|h| u8::from_str_radix(h, 16).ok());
            match hex {
                Some(b) if b != 0 => out.push(b),
                _ => return Err(format!("fmuResourceLocation '{uri}' has a bad %-escape at byte {i}")),
            }
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    Ok(PathBuf::from(OsString::from_vec(out)))
}

#[cfg(test)]
mod tests {
    use super::file_uri_to_path;
    use std::path::Path;

    #[test]
    fn decodes_the_forms_importers_send() {
        assert_eq!(file_uri_to_path("file:///tmp/a%20b/resources").unwrap(), Path::new("/tmp/a b/resources"));
        assert_eq!(file_uri_to_path("file:///tmp/x/resources/").unwrap(), Path::new("/tmp/x/resources/"));
        assert_eq!(file_uri_to_path("file://localhost/tmp/x").unwrap(), Path::new("/tmp/x"));
        assert_eq!(file_uri_to_path("FILE:/tmp/%C3%A9t%C3%A9").unwrap(), Path::new("/tmp/été"));
        assert_eq!(file_uri_to_path("file:///tmp/100%25").unwrap(), Path::new("/tmp/100%"));
    }

    #[test]
    fn refuses_what_is_not_a_local_file() {
        for bad in [
            "http://x/y",
            "/tmp/x",
            "file://server/share",
            "file:relative",
            "file:///a%2",
            "file:///a%zz",
            "file:///a%00b",
            "file:///a?b",
            "",
        ] {
            assert!(file_uri_to_path(bad).is_err(), "{bad}");
        }
    }
}

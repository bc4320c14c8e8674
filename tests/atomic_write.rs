//! Files are written whole or not at all, with ordinary permissions.

mod common;

use emtsim::sim::atomic_write::{write_atomic, write_string_atomic};

#[test]
fn a_failed_write_leaves_the_old_file_and_no_temporary() {
    let dir = common::tempdir();
    let path = dir.path().join("keep.txt");
    std::fs::write(&path, "old").unwrap();
    let r = write_atomic(&path, |w| {
        w.write_all(b"half")?;
        Err(std::io::Error::other("disk full"))
    });
    assert!(r.is_err());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "a temporary file was left behind"
    );
}

#[cfg(unix)]
#[test]
fn written_files_are_world_readable_not_private_temporaries() {
    use std::os::unix::fs::PermissionsExt;
    let dir = common::tempdir();
    let path = dir.path().join("new.csv");
    write_string_atomic(&path, "a,b\n").unwrap();
    assert_eq!(
        std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
        0o644
    );
    // Replacing a file keeps its permissions.
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
    write_string_atomic(&path, "c,d\n").unwrap();
    assert_eq!(
        std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
        0o640
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "c,d\n");
}

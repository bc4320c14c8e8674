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

use emtsim::sim::atomic_write::{TrackedTemporary, remove_temporaries_where};
use std::path::Path;

/// The names in `dir` that look like emtsim's temporaries.
fn temporaries_in(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".emtsim-"))
        .collect()
}

#[cfg(unix)]
#[test]
fn a_symlink_is_written_through_not_replaced() {
    let dir = common::tempdir();
    let real = dir.path().join("real.csv");
    std::fs::write(&real, "old").unwrap();
    let link = dir.path().join("l.csv");
    std::os::unix::fs::symlink("real.csv", &link).unwrap();
    write_string_atomic(&link, "new\n").unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink(),
        "the symlink was replaced by a file"
    );
    assert_eq!(std::fs::read_to_string(&real).unwrap(), "new\n");
    // A dangling link creates its target.
    let dangling = dir.path().join("d.csv");
    std::os::unix::fs::symlink("made.csv", &dangling).unwrap();
    write_string_atomic(&dangling, "x\n").unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.path().join("made.csv")).unwrap(),
        "x\n"
    );
    assert!(temporaries_in(dir.path()).is_empty());
}

#[cfg(unix)]
#[test]
fn a_device_is_written_in_place_not_replaced_by_a_file() {
    use std::os::unix::fs::FileTypeExt;
    let dir = common::tempdir();
    // Through a link to /dev/null (were the device replaced, the link would be, not /dev/null).
    let link = dir.path().join("null.csv");
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    write_string_atomic(&link, "discarded\n").unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // A device node of our own (mknod needs root, as the CI runs; skipped where it fails).
    let node = dir.path().join("n");
    let made = std::process::Command::new("mknod")
        .arg(&node)
        .args(["c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success());
    if made {
        write_string_atomic(&node, "discarded\n").unwrap();
        assert!(
            std::fs::symlink_metadata(&node)
                .unwrap()
                .file_type()
                .is_char_device(),
            "the device node was replaced"
        );
    } else {
        eprintln!("mknod is not permitted here: the device-node part is skipped");
    }
    assert!(temporaries_in(dir.path()).is_empty());
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_an_error_not_silence() {
    // /dev/full fails every write with ENOSPC.
    let err = write_string_atomic(Path::new("/dev/full"), "a,b\n").unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("/dev/full"), "{msg}");
    assert!(msg.contains("No space left"), "{msg}");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_written_in_place() {
    use std::io::Read;
    use std::os::unix::fs::FileTypeExt;
    let dir = common::tempdir();
    let fifo = dir.path().join("f");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        eprintln!("mkfifo is missing: skipped");
        return;
    }
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut s = String::new();
            std::fs::File::open(&fifo)
                .unwrap()
                .read_to_string(&mut s)
                .unwrap();
            s
        })
    };
    write_string_atomic(&fifo, "through the pipe\n").unwrap();
    assert_eq!(reader.join().unwrap(), "through the pipe\n");
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo(),
        "the FIFO was replaced"
    );
}

#[test]
fn a_folder_is_an_error_and_stays() {
    let dir = common::tempdir();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let err = write_string_atomic(&sub, "x").unwrap_err().to_string();
    assert!(err.contains("is a folder"), "{err}");
    assert!(sub.is_dir());
    let err = write_string_atomic(&dir.path().join("no/such/dir/x.csv"), "x")
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not exist"), "{err}");
}

#[cfg(unix)]
#[test]
fn new_files_honour_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    // The umask is per process: set it in a shell around the binary.
    let dir = common::tempdir();
    let out = dir.path().join("u.csv");
    let poses = dir.path().join("p.csv");
    std::fs::write(&poses, "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n").unwrap();
    let bin = assert_cmd::cargo::cargo_bin("emtsim");
    let layout = dir.path().join("b.toml");
    emtsim::sim::layout_file::save_layout(&emtsim::sim::presets::preset("b").unwrap(), &layout)
        .unwrap();
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg("umask 077 && \"$0\" forward --layout \"$1\" --poses \"$2\" --out \"$3\"")
        .arg(&bin)
        .arg(&layout)
        .arg(&poses)
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(
        std::fs::metadata(&out).unwrap().permissions().mode() & 0o777,
        0o600
    );
}

#[test]
fn temporaries_are_removed_by_the_signal_cleanup_during_a_write() {
    let dir = common::tempdir();
    let path = dir.path().join("out.csv");
    std::fs::write(&path, "old").unwrap();
    // What the SIGINT handler does, called while the temporary file is being filled.
    let r = write_atomic(&path, |w| {
        w.write_all(b"half")?;
        assert_eq!(temporaries_in(dir.path()).len(), 1);
        assert!(remove_temporaries_where(|p| p.starts_with(dir.path())) >= 1);
        assert!(temporaries_in(dir.path()).is_empty());
        Ok(())
    });
    assert!(r.is_err(), "the rename of a removed temporary must fail");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    // A tracked folder goes too, and a dropped guard forgets its path.
    let folder = dir.path().join(".emtsim-report-x");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("a.csv"), "a").unwrap();
    let guard = TrackedTemporary::new(&folder, true);
    assert_eq!(remove_temporaries_where(|p| p.starts_with(dir.path())), 1);
    assert!(!folder.exists());
    drop(guard);
}

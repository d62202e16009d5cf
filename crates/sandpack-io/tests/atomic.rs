//! Atomic writes: a writer that fails (or panics) half-way must leave the previous file
//! byte-for-byte intact and no temporary file in the directory; a successful write replaces
//! the file. Checkpoints must reject truncated, corrupted and foreign files.

use std::io;
use std::path::{Path, PathBuf};

use sandpack_io::atomic::*;

fn fresh_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("atomic")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn entries(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn success_replaces_file() {
    let d = fresh_dir("ok");
    let p = d.join("a.txt");
    atomic_write(&p, b"old").unwrap();
    atomic_write(&p, b"new contents").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"new contents");
    assert_eq!(entries(&d), ["a.txt"]);
}

#[test]
fn failing_writer_leaves_old_file_and_no_temp() {
    let d = fresh_dir("fail");
    let p = d.join("a.txt");
    atomic_write(&p, b"precious").unwrap();
    let r = atomic_write_with(&p, |w| {
        // Enough to overflow the buffer, so bytes really reach the temporary file.
        w.write_all(&vec![b'x'; 200_000])?;
        Err(io::Error::other("disk on fire"))
    });
    let e = r.unwrap_err();
    assert!(e.to_string().contains("disk on fire") && e.to_string().contains("a.txt"));
    assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    assert_eq!(entries(&d), ["a.txt"]);
}

#[test]
fn panicking_writer_leaves_no_temp() {
    let d = fresh_dir("panic");
    let p = d.join("a.txt");
    let r = std::panic::catch_unwind(|| {
        let _ = atomic_write_with(&p, |w| {
            w.write_all(b"partial")?;
            panic!("writer bug");
        });
    });
    assert!(r.is_err());
    assert!(entries(&d).is_empty());
}

#[test]
fn missing_directory_is_an_error_naming_the_path() {
    let d = fresh_dir("nodir");
    let e = atomic_write(d.join("no/such/dir/x.bin"), b"1").unwrap_err();
    assert!(e.to_string().contains("x.bin"));
}

#[test]
fn checkpoint_round_trip_and_damage_detected() {
    let d = fresh_dir("ckpt");
    let p = d.join("state.ckpt");
    let payload: Vec<u8> = (0..10_000u32).flat_map(|i| i.to_le_bytes()).collect();
    write_checkpoint(&p, &payload).unwrap();
    assert_eq!(read_checkpoint(&p).unwrap(), payload);

    let good = std::fs::read(&p).unwrap();
    let mut flipped = good.clone();
    let k = flipped.len() - 100;
    flipped[k] ^= 1;
    std::fs::write(&p, &flipped).unwrap();
    assert!(matches!(
        read_checkpoint(&p),
        Err(CheckpointError::Checksum { .. })
    ));

    std::fs::write(&p, &good[..good.len() - 1]).unwrap();
    assert!(matches!(
        read_checkpoint(&p),
        Err(CheckpointError::Truncated { .. })
    ));

    std::fs::write(&p, b"x y z r\n0 0 0 1\n").unwrap();
    let e = read_checkpoint(&p).unwrap_err();
    assert!(matches!(e, CheckpointError::NotACheckpoint { .. }));
    assert!(e.to_string().contains("state.ckpt"));
}

//! The persisted boot counter and blobs: session ids never repeat across
//! "reboots", FileStore round-trips and reports corrupt files by name.

use shared_msgs::nvstore::{
    FileStore, FileStoreError, NV_BLOB_MAX, NV_SLOTS, NvBlobStore, NvKey, NvStore, RamStore,
    RamStoreError, SessionIdError, next_session,
};

#[test]
fn next_session_increments_and_persists_before_use() {
    let dir = tempfile::tempdir().unwrap();
    let mut ids = Vec::new();
    for _boot in 0..5 {
        // A fresh FileStore per boot: only what reached the disk survives.
        let mut store = FileStore::open(dir.path()).unwrap();
        ids.push(next_session(&mut store).unwrap());
    }
    assert_eq!(ids, [1, 2, 3, 4, 5]);
    let mut store = FileStore::open(dir.path()).unwrap();
    assert_eq!(store.load_boot_counter().unwrap(), 5);
}

#[test]
fn exhausted_counter_is_an_error_not_a_wrap() {
    let mut store = RamStore::with_boot_counter(u32::MAX);
    assert_eq!(next_session(&mut store), Err(SessionIdError::Exhausted));
    assert_eq!(store.load_boot_counter(), Ok(u32::MAX));
}

#[test]
fn file_store_blobs_round_trip_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = FileStore::open(dir.path().join("nv")).unwrap();
    let mut buf = [0u8; NV_BLOB_MAX];
    assert_eq!(store.read(NvKey::ExecutorState, &mut buf).unwrap(), None);
    store.write(NvKey::ExecutorState, b"command 17").unwrap();
    store.write(NvKey::User(0xa5), b"other").unwrap();
    store.write(NvKey::ExecutorState, b"command 18").unwrap();
    let mut reopened = FileStore::open(dir.path().join("nv")).unwrap();
    let n = reopened
        .read(NvKey::ExecutorState, &mut buf)
        .unwrap()
        .unwrap();
    assert_eq!(&buf[..n], b"command 18");
    let n = reopened.read(NvKey::User(0xa5), &mut buf).unwrap().unwrap();
    assert_eq!(&buf[..n], b"other");
    // No temp files left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("nv"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    assert!(matches!(
        reopened.write(NvKey::User(1), &[0u8; NV_BLOB_MAX + 1]),
        Err(FileStoreError::BlobTooLarge { .. })
    ));
    assert!(matches!(
        reopened.read(NvKey::ExecutorState, &mut [0u8; 3]),
        Err(FileStoreError::BufferTooSmall {
            needed: 10,
            got: 3,
            ..
        })
    ));
}

#[test]
fn corrupt_boot_counter_file_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = FileStore::open(dir.path()).unwrap();
    std::fs::write(store.boot_counter_path(), b"twelve\n").unwrap();
    let err = store.load_boot_counter().unwrap_err();
    assert!(matches!(err, FileStoreError::Corrupt { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("boot_counter") && text.contains("twelve"),
        "{text}"
    );
    // And next_session refuses rather than restarting from 0 (nonce reuse).
    assert!(matches!(
        next_session(&mut store),
        Err(SessionIdError::Store(_))
    ));
    std::fs::write(store.boot_counter_path(), [0xff, 0xfe]).unwrap();
    assert!(matches!(
        store.load_boot_counter(),
        Err(FileStoreError::Corrupt { .. })
    ));
}

#[test]
fn unreadable_store_directory_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let err = FileStore::open(&file).unwrap_err();
    assert!(matches!(err, FileStoreError::Io { .. }));
    assert!(err.to_string().contains("not-a-dir"));
}

#[test]
fn ram_store_blobs_and_limits() {
    let mut store = RamStore::new();
    assert_eq!(next_session(&mut store), Ok(1));
    assert_eq!(next_session(&mut store), Ok(2));
    let mut buf = [0u8; 8];
    assert_eq!(store.read(NvKey::ExecutorState, &mut buf), Ok(None));
    store.write(NvKey::ExecutorState, b"abc").unwrap();
    store.write(NvKey::ExecutorState, b"abcd").unwrap();
    assert_eq!(store.read(NvKey::ExecutorState, &mut buf), Ok(Some(4)));
    assert_eq!(&buf[..4], b"abcd");
    assert_eq!(
        store.read(NvKey::ExecutorState, &mut buf[..2]),
        Err(RamStoreError::BufferTooSmall { needed: 4, got: 2 })
    );
    for k in 1..NV_SLOTS as u8 {
        store.write(NvKey::User(k), &[k]).unwrap();
    }
    assert_eq!(
        store.write(NvKey::User(200), b"x"),
        Err(RamStoreError::Full)
    );
    assert_eq!(
        store.write(NvKey::User(1), &[0u8; NV_BLOB_MAX + 1]),
        Err(RamStoreError::BlobTooLarge {
            len: NV_BLOB_MAX + 1
        })
    );
}

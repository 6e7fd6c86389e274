//! `include/mca.h` is what cbindgen makes of `src/lib.rs` now (regenerate it with
//! `MCA_WRITE_HEADER=1 cargo test -p mca-capi --test header`).

#[test]
fn the_committed_header_is_current() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(format!("{dir}/cbindgen.toml")).unwrap();
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen reads src/lib.rs")
        .write(&mut generated);
    let path = format!("{dir}/include/mca.h");
    if std::env::var_os("MCA_WRITE_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/mca.h is stale: MCA_WRITE_HEADER=1 cargo test -p mca-capi --test header"
    );
}

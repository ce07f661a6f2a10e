//! Generated code compiles and runs for valid declarations; invalid ones give
//! the compile errors in `ui/fail/*.stderr`. The snapshots depend on the
//! compiler's formatting: regenerate them (`TRYBUILD=overwrite`) only for a
//! deliberate message change.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.pass("ui/pass/*.rs");
    t.compile_fail("ui/fail/*.rs");
}
